/* Firmware side of the configuration: the defaults and the whole-config check that
 * hexa_target_init() runs (portable C99, no heap; the string parser is host-only, hexa_config.c). */
#include <math.h>

#include "hexa_firmware_internal.h"

/* Home drive angles of the default geometry [rad] (hexa_kinematics Geometry.default()). */
static const double HOME[HEXA_NUM_AXES] = {3.141592653589793, 0.0, 5.235987755982989,
                                           2.0943951023931957, 1.0471975511965974,
                                           4.1887902047863905};

void hexa_config_defaults(hexa_config_t *cfg)
{
    hexa_fw_config_t *f = &cfg->firmware;
    hexa_faults_t *x = &cfg->faults;
    int k;

    cfg->rate_hz = 500.0;
    for (k = 0; k < HEXA_NUM_AXES; k++) {
        cfg->initial_positions[k] = HOME[k];
    }
    hexa_plant_defaults(&cfg->plant);
    f->boot_time = 0.1;
    f->heartbeat_timeout = 0.15;
    f->command_timeout = 0.02;
    f->torque_limit = 12.0;
    f->counter_max_gap = 3;
    f->error_window = 1.0;
    f->crc_error_limit = 10;
    f->counter_error_limit = 10;
    f->range_error_limit = 10;
    f->stall_torque = 8.0;
    f->stall_velocity = 0.05;
    f->stall_time = 0.3;
    f->encoder_max_speed = 100.0;
    f->status_period = 0.0;
    f->effort_period = 0.0;
    x->rx_drop = 0.0;
    x->tx_drop = 0.0;
    x->tx_delay_cycles = 0;
    x->tx_bit_flip = 0.0;
    x->silent = 0;
    x->stuck_axis = -1;
    x->dead_axis = -1;
    x->encoder_noise_axis = -1;
    x->encoder_noise_counts = 0;
    x->has_reboot_at = 0;
    x->reboot_at = 0.0;
    x->seed = 0u;
}

static int finite_min(double v, double minimum)
{
    return isfinite(v) && !(v < minimum);
}

int hexa_faults_check(const hexa_faults_t *x, const char **what)
{
    *what = "faults.rx_drop, tx_drop, tx_bit_flip: must be fractions in [0, 1]";
    if (!finite_min(x->rx_drop, 0.0) || x->rx_drop > 1.0 || !finite_min(x->tx_drop, 0.0)
        || x->tx_drop > 1.0 || !finite_min(x->tx_bit_flip, 0.0) || x->tx_bit_flip > 1.0) {
        return -1;
    }
    *what = "faults.tx_delay_cycles: must be an integer in 0..63";
    if (x->tx_delay_cycles < 0 || x->tx_delay_cycles > HEXA_MAX_TX_DELAY) {
        return -1;
    }
    *what = "faults.encoder_noise_counts: must be an integer in 0..2^30";
    if (x->encoder_noise_counts < 0 || x->encoder_noise_counts > HEXA_MAX_NOISE_COUNTS) {
        return -1;
    }
    *what = "faults.stuck_axis, dead_axis, encoder_noise_axis: must be null or an axis 0..5";
    if (x->stuck_axis < -1 || x->stuck_axis >= HEXA_NUM_AXES || x->dead_axis < -1
        || x->dead_axis >= HEXA_NUM_AXES || x->encoder_noise_axis < -1
        || x->encoder_noise_axis >= HEXA_NUM_AXES) {
        return -1;
    }
    *what = "faults.reboot_at: must be a finite number >= 0";
    if (x->has_reboot_at && !finite_min(x->reboot_at, 0.0)) {
        return -1;
    }
    *what = "";
    return 0;
}

int hexa_config_check(const hexa_config_t *cfg, const char **what)
{
    const hexa_fw_config_t *f = &cfg->firmware;
    int k;

    *what = "rate_hz: must be a number in 1..10000 Hz";
    if (!(cfg->rate_hz >= 1.0 && cfg->rate_hz <= 10000.0)) {
        return -1;
    }
    *what = "initial_positions: need six finite angles";
    for (k = 0; k < HEXA_NUM_AXES; k++) {
        if (!isfinite(cfg->initial_positions[k])) {
            return -1;
        }
    }
    if (hexa_plant_check(&cfg->plant, what) != 0) {
        return -1;
    }
    *what = "firmware.boot_time, error_window, stall_torque, stall_velocity, stall_time: must be "
            "finite numbers >= 0";
    if (!finite_min(f->boot_time, 0.0) || !finite_min(f->error_window, 0.0)
        || !finite_min(f->stall_torque, 0.0) || !finite_min(f->stall_velocity, 0.0)
        || !finite_min(f->stall_time, 0.0)) {
        return -1;
    }
    *what = "firmware.heartbeat_timeout, command_timeout, torque_limit, encoder_max_speed: must be "
            "finite numbers >= 1e-9";
    if (!finite_min(f->heartbeat_timeout, 1e-9) || !finite_min(f->command_timeout, 1e-9)
        || !finite_min(f->torque_limit, 1e-9) || !finite_min(f->encoder_max_speed, 1e-9)) {
        return -1;
    }
    *what = "firmware.status_period, effort_period: must be null (0) or finite numbers >= 1e-9";
    if (!finite_min(f->status_period, 0.0) || !finite_min(f->effort_period, 0.0)
        || (f->status_period > 0.0 && f->status_period < 1e-9)
        || (f->effort_period > 0.0 && f->effort_period < 1e-9)) {
        return -1;
    }
    *what = "firmware.counter_max_gap: must be an integer in 1..15";
    if (f->counter_max_gap < 1 || f->counter_max_gap > 15) {
        return -1;
    }
    *what = "firmware.crc/counter/range_error_limit: must be integers in 0..1023";
    if (f->crc_error_limit < 0 || f->crc_error_limit > HEXA_MAX_ERROR_LIMIT
        || f->counter_error_limit < 0 || f->counter_error_limit > HEXA_MAX_ERROR_LIMIT
        || f->range_error_limit < 0 || f->range_error_limit > HEXA_MAX_ERROR_LIMIT) {
        return -1;
    }
    return hexa_faults_check(&cfg->faults, what);
}
