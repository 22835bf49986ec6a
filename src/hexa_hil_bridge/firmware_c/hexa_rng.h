/* MT19937 with CPython's seeding and draws (random.Random): the fault injection draws the
 * same numbers as the Python firmware for the same seed (see README.md). */
#ifndef HEXA_RNG_H
#define HEXA_RNG_H

#include <stdint.h>

#define HEXA_RNG_N 624

typedef struct {
    uint32_t mt[HEXA_RNG_N];
    int index;
} hexa_rng_t;

/* random.Random(seed) for 0 <= seed < 2**64. */
void hexa_rng_seed(hexa_rng_t *r, uint64_t seed);
uint32_t hexa_rng_u32(hexa_rng_t *r);
/* random(): a double in [0, 1) with 53 random bits (not in the firmware's path: see chance). */
double hexa_rng_random(hexa_rng_t *r);
/* The threshold of a probability p in [0, 1] for hexa_rng_chance: ceil(p 2^32) - 1 (0 for
 * p = 0, which callers do not draw for). Computed when the probability is set. */
uint32_t hexa_rng_threshold(double p);
/* One 32-bit draw: 1 with probability (threshold + 1) / 2^32 (integers only, as on a C28x). */
int hexa_rng_chance(hexa_rng_t *r, uint32_t threshold);
/* randrange(n) = _randbelow(n), 1 <= n < 2**32. */
uint32_t hexa_rng_below(hexa_rng_t *r, uint64_t n);
/* randint(a, b), 0 <= b - a < 2**32 - 1. */
int64_t hexa_rng_randint(hexa_rng_t *r, int64_t a, int64_t b);

#endif
