/* Test driver for sanitizer builds (test_c_target.py): a scenario through the host protocol,
 * then random frames and every fault-injection knob; checks a few invariants. Exit 0 if all
 * held. Usage: fuzz_main [N_RANDOM_FRAMES [SEED]] */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hexa.h"
#include "hexa_config.h"
#include "hexa_firmware.h"
#include "lockstep.h"

static hexa_target_t target;
static hexa_frame_t out[HEXA_MAX_STEP_FRAMES];
static unsigned hb_counter, cmd_counter[2];
static int failures;

#define CHECK(cond)                                                                    \
    do {                                                                               \
        if (!(cond)) {                                                                 \
            fprintf(stderr, "fuzz_main: check failed line %d: %s\n", __LINE__, #cond); \
            failures++;                                                                \
        }                                                                              \
    } while (0)

static int heartbeat(unsigned mode)
{
    struct hexa_host_heartbeat_t m;
    uint8_t buf[3];
    hexa_octet_t oct[3];

    hb_counter = (hb_counter + 1u) & 0xFu;
    m.hb_crc = 0;
    m.hb_counter = (uint8_t)hb_counter;
    m.hb_mode_request = (uint8_t)mode;
    m.hb_protocol_version = 2;
    (void)hexa_host_heartbeat_pack(buf, &m, sizeof buf);
    hexa_bytes_from_codec(oct, buf, 3);
    oct[0] = HEXA_OCTET(hexa_frame_crc(HEXA_HOST_HEARTBEAT_FRAME_ID, oct, 3));
    return hexa_target_receive(&target, HEXA_HOST_HEARTBEAT_FRAME_ID, 0u, oct, 3);
}

static void commands(const double e[6])
{
    int g;

    for (g = 0; g < 2; g++) {
        uint8_t buf[8];
        hexa_octet_t oct[8];
        uint32_t id = HEXA_HOST_CMD_A_FRAME_ID + (uint32_t)g;
        cmd_counter[g] = (cmd_counter[g] + 1u) & 0xFu;
        if (g == 0) {
            struct hexa_host_cmd_a_t m;
            memset(&m, 0, sizeof m);
            m.cmd_a_counter = (uint8_t)cmd_counter[0];
            m.cmd_a_effort_drive_a1 = (int16_t)(e[0] * 1000.0);
            m.cmd_a_effort_drive_b1 = (int16_t)(e[1] * 1000.0);
            m.cmd_a_effort_drive_a2 = (int16_t)(e[2] * 1000.0);
            (void)hexa_host_cmd_a_pack(buf, &m, sizeof buf);
        } else {
            struct hexa_host_cmd_b_t m;
            memset(&m, 0, sizeof m);
            m.cmd_b_counter = (uint8_t)cmd_counter[1];
            m.cmd_b_effort_drive_b2 = (int16_t)(e[3] * 1000.0);
            m.cmd_b_effort_drive_a3 = (int16_t)(e[4] * 1000.0);
            m.cmd_b_effort_drive_b3 = (int16_t)(e[5] * 1000.0);
            (void)hexa_host_cmd_b_pack(buf, &m, sizeof buf);
        }
        hexa_bytes_from_codec(oct, buf, 8);
        oct[0] = HEXA_OCTET(hexa_frame_crc(id, oct, 8));
        CHECK(hexa_target_receive(&target, id, 0u, oct, 8) <= HEXA_RX_BOOT);
    }
}

static void step(int n)
{
    int i;

    for (i = 0; i < n; i++) {
        size_t k, got = hexa_target_step(&target, out, HEXA_MAX_STEP_FRAMES);
        CHECK(got <= HEXA_MAX_STEP_FRAMES);
        for (k = 0; k < got; k++) {
            CHECK(out[k].len == 6u || out[k].len == 8u);
        }
        CHECK(target.state >= HEXA_BOOT && target.state <= HEXA_ESTOP);
    }
}

static unsigned long long lcg = 88172645463325252ull;

static unsigned rnd(unsigned n)
{
    lcg ^= lcg << 13;
    lcg ^= lcg >> 7;
    lcg ^= lcg << 17;
    return (unsigned)(lcg % n);
}

int main(int argc, char **argv)
{
    hexa_config_t cfg;
    hexa_info_t info;
    const char *what = "";
    char err[200];
    double e[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    long n_random = argc > 1 ? atol(argv[1]) : 5000;
    int i, k;

    if (argc > 2) {
        lcg = (unsigned long long)atol(argv[2]) * 2654435761ull + 1ull;
    }
    hexa_config_defaults(&cfg);
    CHECK(hexa_config_parse(&cfg, "# test\nplant.substeps = 3\n faults.seed = 9 \n\n", err,
                            sizeof err) == 0);
    CHECK(hexa_config_parse(&cfg, "plant.substeps = x\n", err, sizeof err) != 0);
    CHECK(hexa_config_parse(&cfg, "nonsense\n", err, sizeof err) != 0);
    CHECK(hexa_config_set(&cfg, "initial_positions_deg", "0,1,2,3,4,5", err, sizeof err) == 0);
    CHECK(hexa_config_set(&cfg, "initial_positions_deg", "0,1,2", err, sizeof err) != 0);
    CHECK(hexa_config_set(&cfg, "faults.stuck_axis", "null", err, sizeof err) == 0);
    CHECK(hexa_target_init(&target, &cfg, &what) == 0);

    /* scenario: boot, acknowledge the reboot, enable, a torque profile, watchdogs, e-stop */
    CHECK(heartbeat(HEXA_ENABLE) == HEXA_RX_BOOT);
    step(51);
    CHECK(target.state == HEXA_IDLE);
    CHECK(heartbeat(HEXA_FAULT_RESET) == HEXA_RX_ACCEPTED);
    step(1);
    CHECK(heartbeat(HEXA_ENABLE) == HEXA_RX_ACCEPTED);
    step(1);
    CHECK(target.state == HEXA_ENABLED);
    for (i = 0; i < 500; i++) {
        for (k = 0; k < 6; k++) {
            e[k] = (double)((i * (k + 1)) % 200 - 100) * 0.11;
        }
        if (i % 10 == 0) {
            (void)heartbeat(HEXA_ENABLE);
        }
        commands(e);
        step(1);
    }
    CHECK(target.state == HEXA_ENABLED);
    step(15); /* commands stop: COMMAND_TIMEOUT */
    CHECK(target.state == HEXA_FAULT && (target.faults_word & HEXA_F_COMMAND_TIMEOUT));
    CHECK(heartbeat(HEXA_MODE_ESTOP) == HEXA_RX_ACCEPTED);
    step(1);
    CHECK(target.state == HEXA_ESTOP);
    CHECK(heartbeat(HEXA_FAULT_RESET) == HEXA_RX_ACCEPTED);
    step(1);
    CHECK(target.state == HEXA_IDLE);

    /* random frames, a step every 20 */
    for (i = 0; i < n_random; i++) {
        hexa_octet_t d[16];
        size_t len = rnd(10);
        uint32_t id = rnd(3) == 0 ? (rnd(2) ? 0x80u : 0x100u + rnd(2)) : rnd(0x800);
        int r;
        for (k = 0; k < (int)len; k++) {
            d[k] = HEXA_OCTET(rnd(256));
        }
        if (rnd(2) && (id == 0x80u || id == 0x100u || id == 0x101u) && len > 0) {
            d[0] = HEXA_OCTET(hexa_frame_crc(id, d, len));
        }
        r = hexa_target_receive(&target, id, rnd(50) == 0 ? HEXA_RX_FLAG_EXTENDED : 0u, d, len);
        CHECK(r >= HEXA_RX_ACCEPTED && r <= HEXA_RX_BOOT);
        if (i % 20 == 0) {
            step(1);
        }
        if (i % 1000 == 0) {
            (void)heartbeat((unsigned)rnd(4));
        }
    }

    /* every fault-injection knob, then a reboot */
    CHECK(hexa_target_set_fault(&target, "tx_drop", "0.2", err, sizeof err) == 0);
    CHECK(hexa_target_set_fault(&target, "tx_bit_flip", "0.5", err, sizeof err) == 0);
    CHECK(hexa_target_set_fault(&target, "tx_delay_cycles", "63", err, sizeof err) == 0);
    CHECK(hexa_target_set_fault(&target, "rx_drop", "0.3", err, sizeof err) == 0);
    CHECK(hexa_target_set_fault(&target, "encoder_noise_axis", "2", err, sizeof err) == 0);
    CHECK(hexa_target_set_fault(&target, "encoder_noise_counts", "1073741824", err,
                                sizeof err) == 0);
    CHECK(hexa_target_set_fault(&target, "stuck_axis", "5", err, sizeof err) == 0);
    CHECK(hexa_target_set_fault(&target, "tx_delay_cycles", "64", err, sizeof err) != 0);
    CHECK(hexa_target_set_fault(&target, "rx_drop", "1.5", err, sizeof err) != 0);
    CHECK(hexa_target_set_fault(&target, "bogus", "1", err, sizeof err) != 0);
    for (i = 0; i < 200; i++) {
        if (i % 10 == 0) {
            (void)heartbeat(HEXA_FAULT_RESET);
        }
        commands(e);
        step(1);
    }
    CHECK(hexa_target_set_fault(&target, "tx_delay_cycles", "0", err, sizeof err) == 0);
    CHECK(hexa_target_set_fault(&target, "silent", "true", err, sizeof err) == 0);
    step(3);
    CHECK(hexa_target_set_fault(&target, "reboot_at", "0", err, sizeof err) == 0);
    for (i = 0; i < 100; i++) { /* more heartbeats than a cycle holds: mode_events_lost */
        (void)heartbeat(HEXA_DISABLE);
    }
    step(1);
    CHECK(target.boot_count == 2u && target.state == HEXA_BOOT);
    hexa_target_set_bus_state(&target, 300, -5, 0);
    CHECK(target.tec == 255u && target.rec == 0u && target.bus_error);
    step(100);
    hexa_api_info(&target, &info);
    printf("fuzz_main: %ld random frames, cycle %lld, state %d, faults 0x%04X, rejected %lu, "
           "boot_count %lu, failures %d\n",
           n_random, (long long)info.cycle, (int)info.state, (unsigned)info.faults_word,
           (unsigned long)info.rejected, (unsigned long)info.boot_count, failures);
    return failures == 0 ? 0 : 1;
}
