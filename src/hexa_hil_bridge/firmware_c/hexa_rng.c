#include "hexa_rng.h"

#include <math.h>

#define MT_M 397
#define MT_MATRIX 0x9908B0DFul
#define MT_UPPER 0x80000000ul
#define MT_LOWER 0x7FFFFFFFul
#define M32 0xFFFFFFFFul

static void init_genrand(hexa_rng_t *r, uint32_t s)
{
    int i;

    r->mt[0] = (uint32_t)(s & M32);
    for (i = 1; i < HEXA_RNG_N; i++) {
        uint32_t prev = r->mt[i - 1];
        r->mt[i] = (uint32_t)((1812433253ul * (prev ^ (prev >> 30)) + (uint32_t)i) & M32);
    }
    r->index = HEXA_RNG_N;
}

/* CPython seeds an int through init_by_array() with its 32-bit words, least significant first. */
void hexa_rng_seed(hexa_rng_t *r, uint64_t seed)
{
    uint32_t key[2];
    int len = 1, i = 1, j = 0, k;

    key[0] = (uint32_t)(seed & M32);
    key[1] = (uint32_t)((seed >> 32) & M32);
    if (key[1] != 0u) {
        len = 2;
    }
    init_genrand(r, 19650218ul);
    for (k = (HEXA_RNG_N > len ? HEXA_RNG_N : len); k > 0; k--) {
        uint32_t prev = r->mt[i - 1];
        r->mt[i] = (uint32_t)(((r->mt[i] ^ ((prev ^ (prev >> 30)) * 1664525ul)) + key[j]
                               + (uint32_t)j) & M32);
        i++;
        j++;
        if (i >= HEXA_RNG_N) {
            r->mt[0] = r->mt[HEXA_RNG_N - 1];
            i = 1;
        }
        if (j >= len) {
            j = 0;
        }
    }
    for (k = HEXA_RNG_N - 1; k > 0; k--) {
        uint32_t prev = r->mt[i - 1];
        r->mt[i] = (uint32_t)(((r->mt[i] ^ ((prev ^ (prev >> 30)) * 1566083941ul))
                               - (uint32_t)i) & M32);
        i++;
        if (i >= HEXA_RNG_N) {
            r->mt[0] = r->mt[HEXA_RNG_N - 1];
            i = 1;
        }
    }
    r->mt[0] = (uint32_t)MT_UPPER;
    r->index = HEXA_RNG_N;
}

static uint32_t twist_one(uint32_t a, uint32_t b, uint32_t far)
{
    uint32_t y = (uint32_t)((a & MT_UPPER) | (b & MT_LOWER));

    return (uint32_t)(far ^ (y >> 1) ^ ((y & 1u) != 0u ? MT_MATRIX : 0ul));
}

uint32_t hexa_rng_u32(hexa_rng_t *r)
{
    uint32_t y;

    if (r->index >= HEXA_RNG_N) {
        int kk;

        for (kk = 0; kk < HEXA_RNG_N - MT_M; kk++) {
            r->mt[kk] = twist_one(r->mt[kk], r->mt[kk + 1], r->mt[kk + MT_M]);
        }
        for (; kk < HEXA_RNG_N - 1; kk++) {
            r->mt[kk] = twist_one(r->mt[kk], r->mt[kk + 1], r->mt[kk + MT_M - HEXA_RNG_N]);
        }
        r->mt[HEXA_RNG_N - 1] = twist_one(r->mt[HEXA_RNG_N - 1], r->mt[0], r->mt[MT_M - 1]);
        r->index = 0;
    }
    y = r->mt[r->index++];
    y ^= (y >> 11);
    y ^= (uint32_t)((y << 7) & 0x9D2C5680ul);
    y ^= (uint32_t)((y << 15) & 0xEFC60000ul);
    y ^= (y >> 18);
    return (uint32_t)(y & M32);
}

double hexa_rng_random(hexa_rng_t *r)
{
    uint32_t a = hexa_rng_u32(r) >> 5;
    uint32_t b = hexa_rng_u32(r) >> 6;

    return ((double)a * 67108864.0 + (double)b) * (1.0 / 9007199254740992.0);
}

uint32_t hexa_rng_threshold(double p)
{
    double x = ceil(p * 4294967296.0) - 1.0;

    return x <= 0.0 ? 0u : (x >= 4294967295.0 ? 4294967295u : (uint32_t)x);
}

int hexa_rng_chance(hexa_rng_t *r, uint32_t threshold)
{
    return hexa_rng_u32(r) <= threshold;
}

/* getrandbits(k) for 1 <= k <= 32, then rejection: CPython's _randbelow_with_getrandbits. */
uint32_t hexa_rng_below(hexa_rng_t *r, uint64_t n)
{
    int k = 0;
    uint64_t v = n;
    uint32_t x;

    while (v != 0u) {
        k++;
        v >>= 1;
    }
    if (k > 32) {
        k = 32; /* callers stay below 2**32 (hexa_rng.h) */
    }
    do {
        x = hexa_rng_u32(r) >> (32 - k);
    } while ((uint64_t)x >= n);
    return x;
}

int64_t hexa_rng_randint(hexa_rng_t *r, int64_t a, int64_t b)
{
    return a + (int64_t)hexa_rng_below(r, (uint64_t)(b - a + 1));
}
