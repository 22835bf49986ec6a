#include "hexa_config.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef enum { T_DOUBLE, T_INT, T_BOOL, T_OPT_DOUBLE, T_OPT_INT, T_U64, T_DVEC } kind_t;

typedef struct {
    const char *key;
    kind_t kind;
    size_t offset;  /* into hexa_config_t */
    size_t present; /* T_OPT_DOUBLE: offset of the int32 "has" flag; 0: null stored as 0;
                     * T_DVEC: the number of comma-separated doubles */
} field_t;

#define F(name, kind, member) {name, kind, offsetof(hexa_config_t, member), 0}
#define FP(name, member) \
    {"plant." #name, T_DOUBLE, offsetof(hexa_config_t, plant.member), 0}
#define FW(name, kind) {"firmware." #name, kind, offsetof(hexa_config_t, firmware.name), 0}
#define FX(name, kind) {"faults." #name, kind, offsetof(hexa_config_t, faults.name), 0}
#define FM(name, count)                                                                    \
    {"mechanism." #name, (count) == 1 ? T_DOUBLE : T_DVEC,                                 \
     offsetof(hexa_config_t, plant.model.name), (count) == 1 ? 0 : (count)}

static const field_t FIELDS[] = {
    F("rate_hz", T_DOUBLE, rate_hz),
    FP(torque_constant, torque_constant),
    FP(gear_ratio, gear_ratio),
    FP(rotor_inertia, rotor_inertia),
    FP(load_inertia, load_inertia),
    FP(viscous_friction, viscous_friction),
    FP(coulomb_friction, coulomb_friction),
    FP(static_friction, static_friction),
    FP(current_limit, current_limit),
    FP(current_loop_tau, current_loop_tau),
    FP(winding_resistance, winding_resistance),
    {"plant.supply_voltage", T_OPT_DOUBLE, offsetof(hexa_config_t, plant.supply_voltage),
     offsetof(hexa_config_t, plant.has_supply_voltage)},
    FP(brake_torque, brake_torque),
    {"plant.counts_per_rev", T_INT, offsetof(hexa_config_t, plant.counts_per_rev), 0},
    FP(velocity_filter_tau, velocity_filter_tau),
    {"plant.substeps", T_INT, offsetof(hexa_config_t, plant.substeps), 0},
    {"mechanism.enabled", T_BOOL, offsetof(hexa_config_t, plant.mechanism), 0},
    FM(ring_radius, 1),
    FM(rod_length, 1),
    FM(vertices, 6),
    FM(gravity, 3),
    FM(mass, 1),
    FM(com, 3),
    FM(inertia, 9),
    FM(rod_mass, 3),
    FM(rod_weight, 2),
    FM(drive_inertia, 1),
    FM(carriage_mass, 1),
    FM(singular_pivot, 1),
    FW(boot_time, T_DOUBLE),
    FW(heartbeat_timeout, T_DOUBLE),
    FW(command_timeout, T_DOUBLE),
    FW(torque_limit, T_DOUBLE),
    FW(counter_max_gap, T_INT),
    FW(error_window, T_DOUBLE),
    FW(crc_error_limit, T_INT),
    FW(counter_error_limit, T_INT),
    FW(range_error_limit, T_INT),
    FW(stall_torque, T_DOUBLE),
    FW(stall_velocity, T_DOUBLE),
    FW(stall_time, T_DOUBLE),
    FW(encoder_max_speed, T_DOUBLE),
    FW(status_period, T_OPT_DOUBLE),
    FW(effort_period, T_OPT_DOUBLE),
    FX(rx_drop, T_DOUBLE),
    FX(tx_drop, T_DOUBLE),
    FX(tx_delay_cycles, T_INT),
    FX(tx_bit_flip, T_DOUBLE),
    FX(silent, T_BOOL),
    FX(stuck_axis, T_OPT_INT),
    FX(dead_axis, T_OPT_INT),
    FX(encoder_noise_axis, T_OPT_INT),
    FX(encoder_noise_counts, T_INT),
    {"faults.reboot_at", T_OPT_DOUBLE, offsetof(hexa_config_t, faults.reboot_at),
     offsetof(hexa_config_t, faults.has_reboot_at)},
    FX(seed, T_U64),
};

static int is_null(const char *v)
{
    return strcmp(v, "null") == 0 || strcmp(v, "none") == 0 || strcmp(v, "None") == 0
           || strcmp(v, "~") == 0;
}

static int parse_double(const char *v, double *out)
{
    char *end;

    errno = 0;
    *out = strtod(v, &end);
    return end != v && *end == '\0' && errno != ERANGE && isfinite(*out) ? 0 : -1;
}

static int parse_long(const char *v, long long *out)
{
    char *end;

    errno = 0;
    *out = strtoll(v, &end, 10);
    return end != v && *end == '\0' && errno != ERANGE ? 0 : -1;
}

static int fail(char *err, size_t n, const char *key, const char *value, const char *why)
{
    if (err != NULL && n > 0) {
        (void)snprintf(err, n, "%s=%s: %s", key, value, why);
    }
    return -1;
}

static int set_positions(hexa_config_t *cfg, const char *key, const char *value, double unit,
                         char *err, size_t n)
{
    double q[HEXA_NUM_AXES];
    const char *p = value;
    int k;

    if (is_null(value)) {
        hexa_config_t d;
        hexa_config_defaults(&d);
        memcpy(cfg->initial_positions, d.initial_positions, sizeof q);
        return 0;
    }
    for (k = 0; k < HEXA_NUM_AXES; k++) {
        char *end;
        errno = 0;
        q[k] = strtod(p, &end);
        if (end == p || errno == ERANGE || !isfinite(q[k])) {
            return fail(err, n, key, value, "need six finite comma-separated angles, or null");
        }
        while (*end == ' ') {
            end++;
        }
        if (k < HEXA_NUM_AXES - 1) {
            if (*end != ',') {
                return fail(err, n, key, value, "need six comma-separated angles");
            }
            end++;
        } else if (*end != '\0') {
            return fail(err, n, key, value, "need exactly six angles");
        }
        p = end;
    }
    for (k = 0; k < HEXA_NUM_AXES; k++) {
        cfg->initial_positions[k] = unit == 1.0 ? q[k] : q[k] * unit;
    }
    return 0;
}

int hexa_config_set(hexa_config_t *cfg, const char *key, const char *value, char *err,
                    size_t errlen)
{
    size_t i;
    char *base = (char *)cfg;

    if (strcmp(key, "initial_positions_rad") == 0) {
        return set_positions(cfg, key, value, 1.0, err, errlen);
    }
    if (strcmp(key, "initial_positions_deg") == 0) {
        /* math.radians(): x * (pi / 180) */
        return set_positions(cfg, key, value, 3.14159265358979323846 / 180.0, err, errlen);
    }
    for (i = 0; i < sizeof FIELDS / sizeof FIELDS[0]; i++) {
        const field_t *f = &FIELDS[i];
        double d;
        long long l;

        if (strcmp(key, f->key) != 0) {
            continue;
        }
        switch (f->kind) {
        case T_DOUBLE:
            if (parse_double(value, &d) != 0) {
                return fail(err, errlen, key, value, "must be a finite number");
            }
            memcpy(base + f->offset, &d, sizeof d);
            return 0;
        case T_OPT_DOUBLE: {
            int32_t has = 1;
            if (is_null(value)) {
                d = 0.0;
                has = 0;
            } else if (parse_double(value, &d) != 0) {
                return fail(err, errlen, key, value, "must be a finite number or null");
            } else if (f->present == 0 && d <= 0.0) {
                return fail(err, errlen, key, value, "must be > 0 or null");
            }
            memcpy(base + f->offset, &d, sizeof d);
            if (f->present != 0) {
                memcpy(base + f->present, &has, sizeof has);
            }
            return 0;
        }
        case T_INT:
        case T_OPT_INT: {
            int32_t v;
            if (f->kind == T_OPT_INT && is_null(value)) {
                l = -1;
            } else if (parse_long(value, &l) != 0 || l < 0 || l > 0x7FFFFFFFLL) {
                return fail(err, errlen, key, value, "must be an integer >= 0");
            }
            v = (int32_t)l;
            memcpy(base + f->offset, &v, sizeof v);
            return 0;
        }
        case T_BOOL: {
            int32_t v;
            if (strcmp(value, "true") == 0 || strcmp(value, "1") == 0) {
                v = 1;
            } else if (strcmp(value, "false") == 0 || strcmp(value, "0") == 0) {
                v = 0;
            } else {
                return fail(err, errlen, key, value, "must be true or false");
            }
            memcpy(base + f->offset, &v, sizeof v);
            return 0;
        }
        case T_U64: {
            uint64_t v;
            char *end;
            errno = 0;
            v = (uint64_t)strtoull(value, &end, 10);
            if (end == value || *end != '\0' || errno == ERANGE || value[0] == '-') {
                return fail(err, errlen, key, value, "must be an integer in 0..2^64-1");
            }
            memcpy(base + f->offset, &v, sizeof v);
            return 0;
        }
        case T_DVEC: {
            double vals[16];
            const char *p = value;
            size_t k;
            for (k = 0; k < f->present; k++) {
                char *end;
                errno = 0;
                vals[k] = strtod(p, &end);
                if (end == p || errno == ERANGE || !isfinite(vals[k])) {
                    return fail(err, errlen, key, value, "need finite comma-separated numbers");
                }
                while (*end == ' ') {
                    end++;
                }
                if (k + 1 < f->present ? *end != ',' : *end != '\0') {
                    return fail(err, errlen, key, value, "wrong number of values");
                }
                p = end + (k + 1 < f->present ? 1 : 0);
            }
            memcpy(base + f->offset, vals, f->present * sizeof vals[0]);
            return 0;
        }
        default:
            break;
        }
    }
    return fail(err, errlen, key, value, "unknown key");
}

static void trim(char *s)
{
    size_t n = strlen(s), i = 0;

    while (n > 0 && isspace((unsigned char)s[n - 1])) {
        s[--n] = '\0';
    }
    while (s[i] != '\0' && isspace((unsigned char)s[i])) {
        i++;
    }
    if (i > 0) {
        memmove(s, s + i, n - i + 1);
    }
}

int hexa_config_parse(hexa_config_t *cfg, const char *text, char *err, size_t errlen)
{
    char line[512];
    const char *p = text;
    int lineno = 0;

    while (*p != '\0') {
        const char *nl = strchr(p, '\n');
        size_t len = nl != NULL ? (size_t)(nl - p) : strlen(p);
        char *eq, *hash;
        char msg[400];

        lineno++;
        if (len >= sizeof line) {
            if (err != NULL && errlen > 0) {
                (void)snprintf(err, errlen, "line %d: too long", lineno);
            }
            return -1;
        }
        memcpy(line, p, len);
        line[len] = '\0';
        p += len + (nl != NULL ? 1 : 0);
        hash = strchr(line, '#');
        if (hash != NULL) {
            *hash = '\0';
        }
        trim(line);
        if (line[0] == '\0') {
            continue;
        }
        eq = strchr(line, '=');
        if (eq == NULL) {
            if (err != NULL && errlen > 0) {
                (void)snprintf(err, errlen, "line %d: expected key = value", lineno);
            }
            return -1;
        }
        *eq = '\0';
        trim(line);
        trim(eq + 1);
        if (hexa_config_set(cfg, line, eq + 1, msg, sizeof msg) != 0) {
            if (err != NULL && errlen > 0) {
                (void)snprintf(err, errlen, "line %d: %s", lineno, msg);
            }
            return -1;
        }
    }
    return 0;
}

int hexa_target_set_fault(hexa_target_t *t, const char *name, const char *value, char *err,
                          size_t errlen)
{
    hexa_config_t tmp = t->cfg;
    char key[128];
    const char *what;

    if (snprintf(key, sizeof key, "faults.%s", name) >= (int)sizeof key) {
        return fail(err, errlen, name, value, "unknown key");
    }
    if (hexa_config_set(&tmp, key, value, err, errlen) != 0) {
        return -1;
    }
    if (hexa_target_set_faults(t, &tmp.faults, &what) != 0) {
        return fail(err, errlen, key, value, what);
    }
    return 0;
}
