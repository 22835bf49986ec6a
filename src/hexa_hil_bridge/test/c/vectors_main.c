/*
 * hexa CAN protocol v2: checks the cantools-generated C codec (hexa.h/hexa.c, generated from
 * protocol/hexa.dbc) against test vectors written by the Python fast-path codec, and checks the
 * firmware's CRC-8/AUTOSAR (firmware_c/hexa_bytes.c) against the CRC bytes Python put into
 * every frame.
 *
 * Usage: vectors_main VECTORS_FILE
 * Each line of VECTORS_FILE: <id hex> <dlc> <bytes hex> <n> <signal>=<raw int> ... (n pairs);
 * lines starting with '#' are comments. For every vector: pack the raw signal values with the
 * generated *_pack() and compare byte for byte; unpack the expected bytes with *_unpack() and
 * compare every raw signal value; recompute the CRC of every frame.
 * Prints a summary; exits 0 only if everything matched.
 *
 * hexa_crc8() and hexa_frame_crc() mask to 8 bits everywhere, so they also work where CHAR_BIT
 * is 16 (C28x) and each array element holds one octet in its low 8 bits.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hexa.h"
#include "hexa_bytes.h" /* the firmware's CRC (firmware_c/hexa_bytes.c) */

/* ---- per-message glue: X-macro field lists (in DBC order) ---------------------------------- */

#define MAX_SIGNALS 16

typedef struct {
    char name[64];
    long long value;
} pair_t;

#define HB_FIELDS(X) X(hb_crc) X(hb_counter) X(hb_mode_request) X(hb_protocol_version)
#define CMD_A_FIELDS(X) X(cmd_a_crc) X(cmd_a_counter) X(cmd_a_reserved) \
    X(cmd_a_effort_drive_a1) X(cmd_a_effort_drive_b1) X(cmd_a_effort_drive_a2)
#define CMD_B_FIELDS(X) X(cmd_b_crc) X(cmd_b_counter) X(cmd_b_reserved) \
    X(cmd_b_effort_drive_b2) X(cmd_b_effort_drive_a3) X(cmd_b_effort_drive_b3)
#define FB_FIELDS(k, X) X(fb##k##_crc) X(fb##k##_counter) X(fb##k##_enabled) X(fb##k##_fault) \
    X(fb##k##_brake) X(fb##k##_saturated) X(fb##k##_position) X(fb##k##_velocity)
#define FB0_FIELDS(X) FB_FIELDS(0, X)
#define FB1_FIELDS(X) FB_FIELDS(1, X)
#define FB2_FIELDS(X) FB_FIELDS(2, X)
#define FB3_FIELDS(X) FB_FIELDS(3, X)
#define FB4_FIELDS(X) FB_FIELDS(4, X)
#define FB5_FIELDS(X) FB_FIELDS(5, X)
#define STATUS_FIELDS(X) X(st_crc) X(st_counter) X(st_state) X(st_faults) \
    X(st_rejected_frames) X(st_tec) X(st_rec) X(st_boot_count)
#define EFFORT_FIELDS(X) X(eff_crc) X(eff_counter) X(eff_applied_0) X(eff_applied_1) \
    X(eff_applied_2) X(eff_applied_3) X(eff_applied_4) X(eff_applied_5) X(eff_reserved)

#define COUNT_FIELD(f) +1
#define SET_FIELD(f)                      \
    if (strcmp(name, #f) == 0) {          \
        m->f = value;                     \
        return 0;                         \
    }
#define GET_FIELD(f)                      \
    if (strcmp(name, #f) == 0) {          \
        *value = (long long)m->f;         \
        return 0;                         \
    }

/* Defines check_<tag>(): pack the pairs and compare with expected; unpack and compare. */
#define DEFINE_CHECK(tag, FIELDS)                                                            \
    static int set_##tag(struct hexa_##tag##_t *m, const char *name, long long value)       \
    {                                                                                        \
        FIELDS(SET_FIELD)                                                                    \
        return -1;                                                                           \
    }                                                                                        \
    static int get_##tag(const struct hexa_##tag##_t *m, const char *name, long long *value) \
    {                                                                                        \
        FIELDS(GET_FIELD)                                                                    \
        return -1;                                                                           \
    }                                                                                        \
    static int check_##tag(const pair_t *pairs, int n, const uint8_t *expected, size_t dlc, \
                           int line)                                                         \
    {                                                                                        \
        struct hexa_##tag##_t m;                                                             \
        struct hexa_##tag##_t u;                                                             \
        uint8_t packed[8];                                                                   \
        int i;                                                                               \
        int errors = 0;                                                                      \
        long long got = 0;                                                                   \
        if (n != (0 FIELDS(COUNT_FIELD))) {                                                  \
            fprintf(stderr, "line %d: %d signals, expected %d\n", line, n,                 \
                    (0 FIELDS(COUNT_FIELD)));                                                \
            return 1;                                                                        \
        }                                                                                    \
        hexa_##tag##_init(&m);                                                               \
        for (i = 0; i < n; i++) {                                                            \
            if (set_##tag(&m, pairs[i].name, pairs[i].value) != 0) {                         \
                fprintf(stderr, "line %d: unknown signal %s\n", line, pairs[i].name);        \
                return 1;                                                                    \
            }                                                                                \
        }                                                                                    \
        memset(packed, 0xA5, sizeof packed);                                                 \
        if (hexa_##tag##_pack(packed, &m, sizeof packed) != (int)dlc) {                      \
            fprintf(stderr, "line %d: pack returned a wrong length\n", line);                \
            return 1;                                                                        \
        }                                                                                    \
        if (memcmp(packed, expected, dlc) != 0) {                                            \
            fprintf(stderr, "line %d: packed bytes differ from Python's\n", line);           \
            errors++;                                                                        \
        }                                                                                    \
        if (hexa_##tag##_unpack(&u, expected, dlc) != 0) {                                   \
            fprintf(stderr, "line %d: unpack failed\n", line);                               \
            return 1;                                                                        \
        }                                                                                    \
        for (i = 0; i < n; i++) {                                                            \
            if (get_##tag(&u, pairs[i].name, &got) != 0 || got != pairs[i].value) {          \
                fprintf(stderr, "line %d: unpacked %s = %lld, expected %lld\n", line,        \
                        pairs[i].name, got, pairs[i].value);                                 \
                errors++;                                                                    \
            }                                                                                \
        }                                                                                    \
        return errors;                                                                       \
    }

DEFINE_CHECK(host_heartbeat, HB_FIELDS)
DEFINE_CHECK(host_cmd_a, CMD_A_FIELDS)
DEFINE_CHECK(host_cmd_b, CMD_B_FIELDS)
DEFINE_CHECK(target_fb_0, FB0_FIELDS)
DEFINE_CHECK(target_fb_1, FB1_FIELDS)
DEFINE_CHECK(target_fb_2, FB2_FIELDS)
DEFINE_CHECK(target_fb_3, FB3_FIELDS)
DEFINE_CHECK(target_fb_4, FB4_FIELDS)
DEFINE_CHECK(target_fb_5, FB5_FIELDS)
DEFINE_CHECK(target_status, STATUS_FIELDS)
DEFINE_CHECK(target_effort, EFFORT_FIELDS)

static int check_vector(unsigned id, const pair_t *p, int n, const uint8_t *b, size_t dlc,
                        int line)
{
    switch (id) {
    case HEXA_HOST_HEARTBEAT_FRAME_ID: return check_host_heartbeat(p, n, b, dlc, line);
    case HEXA_HOST_CMD_A_FRAME_ID: return check_host_cmd_a(p, n, b, dlc, line);
    case HEXA_HOST_CMD_B_FRAME_ID: return check_host_cmd_b(p, n, b, dlc, line);
    case HEXA_TARGET_FB_0_FRAME_ID: return check_target_fb_0(p, n, b, dlc, line);
    case HEXA_TARGET_FB_1_FRAME_ID: return check_target_fb_1(p, n, b, dlc, line);
    case HEXA_TARGET_FB_2_FRAME_ID: return check_target_fb_2(p, n, b, dlc, line);
    case HEXA_TARGET_FB_3_FRAME_ID: return check_target_fb_3(p, n, b, dlc, line);
    case HEXA_TARGET_FB_4_FRAME_ID: return check_target_fb_4(p, n, b, dlc, line);
    case HEXA_TARGET_FB_5_FRAME_ID: return check_target_fb_5(p, n, b, dlc, line);
    case HEXA_TARGET_STATUS_FRAME_ID: return check_target_status(p, n, b, dlc, line);
    case HEXA_TARGET_EFFORT_FRAME_ID: return check_target_effort(p, n, b, dlc, line);
    default:
        fprintf(stderr, "line %d: unknown id 0x%03X\n", line, id);
        return 1;
    }
}

static int parse_hex_bytes(const char *hex, uint8_t *out, size_t dlc)
{
    size_t i;
    unsigned v;

    if (strlen(hex) != 2u * dlc) {
        return -1;
    }
    for (i = 0; i < dlc; i++) {
        if (sscanf(hex + 2u * i, "%2x", &v) != 1) {
            return -1;
        }
        out[i] = (uint8_t)v;
    }
    return 0;
}

int main(int argc, char **argv)
{
    static const uint8_t check_string[] = "123456789";
    FILE *f;
    char buf[1024];
    int line = 0;
    int vectors = 0;
    int failed = 0;
    int crc_checked = 0;
    int crc_failed = 0;

    if (argc != 2) {
        fprintf(stderr, "usage: %s VECTORS_FILE\n", argv[0]);
        return 2;
    }
    if (hexa_crc8(check_string, 9u) != 0xDFu) {
        fprintf(stderr, "crc8(\"123456789\") = 0x%02X, expected 0xDF\n",
                (unsigned)hexa_crc8(check_string, 9u));
        return 1;
    }
    f = fopen(argv[1], "r");
    if (f == NULL) {
        perror(argv[1]);
        return 2;
    }
    while (fgets(buf, sizeof buf, f) != NULL) {
        unsigned id;
        unsigned dlc;
        char hex[32];
        int n;
        int used;
        int i;
        int errors;
        const char *p = buf;
        pair_t pairs[MAX_SIGNALS];
        uint8_t bytes[8];

        line++;
        if (buf[0] == '#' || buf[0] == '\n') {
            continue;
        }
        if (sscanf(p, "%x %u %31s %d%n", &id, &dlc, hex, &n, &used) != 4 || dlc > 8u ||
            n < 0 || n > MAX_SIGNALS || parse_hex_bytes(hex, bytes, dlc) != 0) {
            fprintf(stderr, "line %d: malformed\n", line);
            fclose(f);
            return 2;
        }
        p += used;
        for (i = 0; i < n; i++) {
            if (sscanf(p, " %63[^=]=%lld%n", pairs[i].name, &pairs[i].value, &used) != 2) {
                fprintf(stderr, "line %d: malformed signal %d\n", line, i);
                fclose(f);
                return 2;
            }
            p += used;
        }
        errors = check_vector(id, pairs, n, bytes, dlc, line);
        crc_checked++;
        if (hexa_frame_crc((uint16_t)id, bytes, dlc) != bytes[0]) {
            fprintf(stderr, "line %d: C CRC 0x%02X != Python CRC 0x%02X\n", line,
                    (unsigned)hexa_frame_crc((uint16_t)id, bytes, dlc), bytes[0]);
            crc_failed++;
            errors++;
        }
        vectors++;
        if (errors != 0) {
            failed++;
        }
    }
    fclose(f);
    printf("vectors: %d, failed: %d; frame CRCs checked: %d, failed: %d; "
           "crc8(\"123456789\") = 0xDF\n",
           vectors, failed, crc_checked, crc_failed);
    return (failed == 0 && vectors > 0) ? 0 : 1;
}
