/* Firmware of the hexa target: state machine, watchdogs, frame checks and rejection counters,
 * fault injection and the target's frames; one hexa_target_t (owned by the caller) holds all
 * state, firmware and plant. The same behaviour as hexa_hil_bridge/firmware.py.
 *
 * Use: hexa_config_defaults(), adjust, hexa_target_init(); per control period: hand every
 * received frame to hexa_target_receive(), then hexa_target_step() returns the frames to send. */
#ifndef HEXA_FIRMWARE_H
#define HEXA_FIRMWARE_H

#include <stddef.h>
#include <stdint.h>

#include "hexa_bytes.h"
#include "hexa_plant.h"
#include "hexa_rng.h"

/* Fixed capacities (no heap). Values beyond them are refused by hexa_config_check(). */
#define HEXA_MAX_ERROR_LIMIT 1023    /* crc/counter/range_error_limit */
#define HEXA_MAX_TX_DELAY 63         /* faults.tx_delay_cycles */
#define HEXA_MAX_MODE_EVENTS 64      /* heartbeat mode requests between two steps */
#define HEXA_MAX_NOISE_COUNTS (1L << 30)
#define HEXA_FRAMES_PER_CYCLE 8      /* 6 feedback + status + effort */
#define HEXA_MAX_STEP_FRAMES ((HEXA_MAX_TX_DELAY + 1) * HEXA_FRAMES_PER_CYCLE)

enum hexa_state { HEXA_BOOT = 0, HEXA_IDLE = 1, HEXA_ENABLED = 2, HEXA_FAULT = 3, HEXA_ESTOP = 4 };
enum hexa_mode { HEXA_DISABLE = 0, HEXA_ENABLE = 1, HEXA_MODE_ESTOP = 2, HEXA_FAULT_RESET = 3 };

/* st_faults bits */
#define HEXA_F_COMMAND_TIMEOUT 0x0001u
#define HEXA_F_HEARTBEAT_TIMEOUT 0x0002u
#define HEXA_F_CRC_ERRORS 0x0004u
#define HEXA_F_COUNTER_ERRORS 0x0008u
#define HEXA_F_RANGE_ERRORS 0x0010u
#define HEXA_F_AXIS_STUCK 0x0020u
#define HEXA_F_ENCODER_FAULT 0x0040u
#define HEXA_F_REBOOTED 0x0080u
#define HEXA_F_BUS_ERROR 0x0100u
#define HEXA_F_VERSION_MISMATCH 0x0200u
#define HEXA_F_ESTOP 0x0400u

/* hexa_target_receive() results: accepted, a rejection reason, or not seen. */
enum hexa_rx {
    HEXA_RX_ACCEPTED = 0,
    HEXA_RX_UNKNOWN_ID = 1,
    HEXA_RX_LENGTH = 2,
    HEXA_RX_CRC = 3,
    HEXA_RX_COUNTER = 4,
    HEXA_RX_RANGE = 5,
    HEXA_RX_VERSION = 6,
    HEXA_RX_DROPPED = 7, /* rx_drop fault injection; not a rejection */
    HEXA_RX_BOOT = 8     /* received during BOOT, ignored; not a rejection */
};
#define HEXA_NUM_REJECT_REASONS 6 /* unknown_id, length, crc, counter, range, version */

/* receive flags */
#define HEXA_RX_FLAG_EXTENDED 1u
#define HEXA_RX_FLAG_REMOTE 2u

typedef struct {
    double boot_time, heartbeat_timeout, command_timeout, torque_limit, error_window;
    double stall_torque, stall_velocity, stall_time, encoder_max_speed;
    double status_period, effort_period; /* [s], <= 0: the DBC's GenMsgCycleTime */
    int32_t counter_max_gap, crc_error_limit, counter_error_limit, range_error_limit;
} hexa_fw_config_t;

typedef struct {
    double rx_drop, tx_drop, tx_bit_flip;
    double reboot_at; /* used if has_reboot_at */
    uint64_t seed;
    int32_t tx_delay_cycles, encoder_noise_counts;
    int32_t stuck_axis, encoder_noise_axis; /* -1: none */
    int32_t dead_axis;                      /* -1: none; else its motor gives no torque */
    int32_t silent, has_reboot_at;
} hexa_faults_t;

typedef struct {
    double rate_hz;
    double initial_positions[HEXA_NUM_AXES]; /* [rad] */
    hexa_plant_params_t plant;
    hexa_fw_config_t firmware;
    hexa_faults_t faults;
} hexa_config_t;

typedef struct {
    uint32_t id;
    uint16_t len;
    hexa_octet_t data[8];
} hexa_frame_t;

/* Rejection times of one kind: the last limit + 1 of them, enough to decide "more than limit
 * within the window" (README.md). */
typedef struct {
    int64_t t[HEXA_MAX_ERROR_LIMIT + 1];
    int32_t head, count;
} hexa_reject_ring_t;

typedef struct {
    /* configuration and derived cycle counts */
    hexa_config_t cfg;
    double dt, jump_limit;
    int64_t boot_cycles, hb_timeout, cmd_timeout, window, stall_cycles;
    int64_t status_every, effort_every;
    hexa_plant_t plant;
    hexa_rng_t rng;
    /* run totals (kept over reboots) */
    int64_t cycle;
    uint32_t boot_count, tec, rec;
    int32_t bus_error;
    uint32_t frames_received, frames_sent, rx_dropped, tx_dropped, ignored_in_boot;
    uint32_t rx_drop_chance, tx_drop_chance, tx_flip_chance; /* hexa_rng_threshold of each */
    uint32_t accepted[3]; /* heartbeat, cmd_a, cmd_b */
    uint32_t mode_events_lost, tx_overflow;
    /* per boot */
    int32_t state;
    uint32_t faults_word;
    int64_t boot_end;
    uint32_t rejected;
    uint32_t rejections[HEXA_NUM_REJECT_REASONS];
    hexa_reject_ring_t reject_times[3]; /* crc, counter, range */
    int32_t last_counter[3];            /* -1: none (after boot or a silent stream) */
    int32_t has_last_accept[3];
    int64_t last_accept[3];
    int32_t last_command_counter;
    double command[HEXA_NUM_AXES];
    int32_t mode_events[HEXA_MAX_MODE_EVENTS];
    int32_t n_mode_events;
    int32_t has_hb_last, hb_mode; /* hb_mode -1: none */
    int64_t hb_last;
    int32_t version_ok;
    int64_t enabled_at;
    int64_t stall[HEXA_NUM_AXES];
    int32_t axis_fault[HEXA_NUM_AXES];
    int32_t has_encoder_jump;
    int64_t encoder_jump_at;
    int32_t has_last_counts;
    int64_t last_counts[HEXA_NUM_AXES];
    uint32_t tx_counter[8]; /* fb0..fb5, status, effort */
    hexa_frame_t tx_queue[HEXA_MAX_TX_DELAY + 1][HEXA_FRAMES_PER_CYCLE];
    int32_t tx_queue_len[HEXA_MAX_TX_DELAY + 1];
    int32_t tx_head, tx_count;
    hexa_velocity_t velocity_est;
    double output[HEXA_NUM_AXES];  /* torque requested of the plant [N m] */
    double applied[HEXA_NUM_AXES]; /* motor torque after the current loop [N m] */
    int32_t brake;
    int64_t counts[HEXA_NUM_AXES];
    double velocity[HEXA_NUM_AXES];
} hexa_target_t;

/* Defaults: config/target_sim.yaml; initial positions: the default geometry's home angles. */
void hexa_config_defaults(hexa_config_t *cfg);
/* 0 if valid, else -1 and *what says which parameter. */
int hexa_config_check(const hexa_config_t *cfg, const char **what);

/* Checks cfg (returns -1 and *what on an error), then powers up: plant at its initial
 * positions, BOOT, boot_count 1. */
int hexa_target_init(hexa_target_t *t, const hexa_config_t *cfg, const char **what);
/* One received frame (octets data[0..len-1], any len); returns an enum hexa_rx. */
int hexa_target_receive(hexa_target_t *t, uint32_t id, unsigned flags,
                        const hexa_octet_t *data, size_t len);
/* One control cycle; writes the frames to send into out (at most max, the rest are dropped and
 * counted in tx_overflow; HEXA_MAX_STEP_FRAMES is always enough) and returns their number. */
size_t hexa_target_step(hexa_target_t *t, hexa_frame_t *out, size_t max);
/* Restart the firmware now (fault injection): BOOT, boot_count + 1, REBOOTED. */
void hexa_target_reboot(hexa_target_t *t);
/* CAN error counters from the bus layer. */
void hexa_target_set_bus_state(hexa_target_t *t, int tec, int rec, int bus_off);
/* Replace the fault-injection knobs (checked; -1 and *what on an error, nothing changed). */
int hexa_target_set_faults(hexa_target_t *t, const hexa_faults_t *f, const char **what);
double hexa_target_time(const hexa_target_t *t);

#endif
