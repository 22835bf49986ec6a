#include "lockstep.h"

#include <stdio.h>
#include <string.h>

#include "hexa_config.h"

size_t hexa_api_sizeof_target(void)
{
    return sizeof(hexa_target_t);
}

size_t hexa_api_sizeof_config(void)
{
    return sizeof(hexa_config_t);
}

size_t hexa_api_sizeof_info(void)
{
    return sizeof(hexa_info_t);
}

size_t hexa_api_sizeof_frame(void)
{
    return sizeof(hexa_frame_t);
}

size_t hexa_api_max_step_frames(void)
{
    return HEXA_MAX_STEP_FRAMES;
}

void hexa_api_config_defaults(hexa_config_t *cfg)
{
    hexa_config_defaults(cfg);
}

int hexa_api_config_set(hexa_config_t *cfg, const char *key, const char *value, char *err,
                        size_t errlen)
{
    return hexa_config_set(cfg, key, value, err, errlen);
}

int hexa_api_init(hexa_target_t *t, const hexa_config_t *cfg, char *err, size_t errlen)
{
    const char *what = "";

    if (hexa_target_init(t, cfg, &what) != 0) {
        if (err != NULL && errlen > 0) {
            (void)snprintf(err, errlen, "%s", what);
        }
        return -1;
    }
    return 0;
}

int hexa_api_receive(hexa_target_t *t, uint32_t id, unsigned flags, const hexa_octet_t *data,
                     size_t len)
{
    return hexa_target_receive(t, id, flags, data, len);
}

size_t hexa_api_step(hexa_target_t *t, hexa_frame_t *out, size_t max)
{
    return hexa_target_step(t, out, max);
}

void hexa_api_reboot(hexa_target_t *t)
{
    hexa_target_reboot(t);
}

void hexa_api_set_bus_state(hexa_target_t *t, int tec, int rec, int bus_off)
{
    hexa_target_set_bus_state(t, tec, rec, bus_off);
}

int hexa_api_set_fault(hexa_target_t *t, const char *name, const char *value, char *err,
                       size_t errlen)
{
    return hexa_target_set_fault(t, name, value, err, errlen);
}

int hexa_api_set_faults(hexa_target_t *t, const char *text, char *err, size_t errlen)
{
    hexa_config_t tmp = t->cfg;
    const char *what = "";

    if (hexa_config_parse(&tmp, text, err, errlen) != 0) {
        return -1;
    }
    if (hexa_target_set_faults(t, &tmp.faults, &what) != 0) {
        if (err != NULL && errlen > 0) {
            (void)snprintf(err, errlen, "%s", what);
        }
        return -1;
    }
    return 0;
}

void hexa_api_info(const hexa_target_t *t, hexa_info_t *o)
{
    int k;

    memset(o, 0, sizeof *o);
    o->time = hexa_target_time(t);
    o->dt = t->dt;
    o->plant_time = t->plant.time;
    o->reboot_at = t->cfg.faults.reboot_at;
    o->has_reboot_at = t->cfg.faults.has_reboot_at;
    for (k = 0; k < HEXA_NUM_AXES; k++) {
        o->output[k] = t->output[k];
        o->applied[k] = t->applied[k];
        o->velocity[k] = t->velocity[k];
        o->q[k] = t->plant.q[k];
        o->v[k] = t->plant.v[k];
        o->current[k] = t->plant.current[k];
        o->counts[k] = t->counts[k];
        o->saturated[k] = t->plant.saturated[k];
        o->stuck[k] = t->plant.stuck[k];
        o->axis_fault[k] = t->axis_fault[k];
    }
    o->cycle = t->cycle;
    o->state = t->state;
    o->brake = t->brake;
    o->last_command_counter = t->last_command_counter;
    o->status_counter = (int32_t)t->tx_counter[6];
    o->faults_word = t->faults_word;
    o->boot_count = t->boot_count;
    o->rejected = t->rejected;
    o->tec = t->tec;
    o->rec = t->rec;
    o->frames_received = t->frames_received;
    o->frames_sent = t->frames_sent;
    o->rx_dropped = t->rx_dropped;
    o->tx_dropped = t->tx_dropped;
    o->ignored_in_boot = t->ignored_in_boot;
    o->mode_events_lost = t->mode_events_lost;
    o->tx_overflow = t->tx_overflow;
    for (k = 0; k < HEXA_NUM_REJECT_REASONS; k++) {
        o->rejections[k] = t->rejections[k];
    }
    for (k = 0; k < 3; k++) {
        o->accepted[k] = t->accepted[k];
    }
}

void hexa_api_discrete(const hexa_target_t *t, double out[10])
{
    const hexa_discrete_t *d = &t->plant.d;

    out[0] = d->ii;
    out[1] = d->iu;
    out[2] = d->vi;
    out[3] = d->vv;
    out[4] = d->vu;
    out[5] = d->vf;
    out[6] = d->qi;
    out[7] = d->qv;
    out[8] = d->qu;
    out[9] = d->qf;
}
