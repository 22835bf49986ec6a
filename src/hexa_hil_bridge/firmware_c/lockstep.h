/* Flat API of the target for foreign callers (Python ctypes): opaque buffers of the sizes
 * returned below, key=value configuration, and a snapshot struct of the observable state. */
#ifndef HEXA_LOCKSTEP_H
#define HEXA_LOCKSTEP_H

#include <stddef.h>
#include <stdint.h>

#include "hexa_firmware.h"

typedef struct {
    double time, dt, plant_time, reboot_at;
    double output[HEXA_NUM_AXES], applied[HEXA_NUM_AXES], velocity[HEXA_NUM_AXES];
    double q[HEXA_NUM_AXES], v[HEXA_NUM_AXES], current[HEXA_NUM_AXES];
    int64_t cycle;
    int64_t counts[HEXA_NUM_AXES];
    int32_t state, brake, last_command_counter, status_counter;
    uint32_t faults_word, boot_count, rejected, tec, rec;
    uint32_t frames_received, frames_sent, rx_dropped, tx_dropped, ignored_in_boot;
    uint32_t mode_events_lost, tx_overflow;
    uint32_t rejections[HEXA_NUM_REJECT_REASONS];
    uint32_t accepted[3];
    int32_t saturated[HEXA_NUM_AXES], stuck[HEXA_NUM_AXES], axis_fault[HEXA_NUM_AXES];
    int32_t has_reboot_at;
} hexa_info_t;

size_t hexa_api_sizeof_target(void);
size_t hexa_api_sizeof_config(void);
size_t hexa_api_sizeof_info(void);
size_t hexa_api_sizeof_frame(void);
size_t hexa_api_max_step_frames(void);
void hexa_api_config_defaults(hexa_config_t *cfg);
int hexa_api_config_set(hexa_config_t *cfg, const char *key, const char *value, char *err,
                        size_t errlen);
int hexa_api_init(hexa_target_t *t, const hexa_config_t *cfg, char *err, size_t errlen);
int hexa_api_receive(hexa_target_t *t, uint32_t id, unsigned flags, const hexa_octet_t *data,
                     size_t len);
size_t hexa_api_step(hexa_target_t *t, hexa_frame_t *out, size_t max);
void hexa_api_reboot(hexa_target_t *t);
void hexa_api_set_bus_state(hexa_target_t *t, int tec, int rec, int bus_off);
int hexa_api_set_fault(hexa_target_t *t, const char *name, const char *value, char *err,
                       size_t errlen);
/* Several "faults.<name> = value" lines at once: all applied, or none (-1, err); only the
 * faults section of the text takes effect. */
int hexa_api_set_faults(hexa_target_t *t, const char *text, char *err, size_t errlen);
void hexa_api_info(const hexa_target_t *t, hexa_info_t *out);
/* The plant's sub-step map: ii, iu, vi, vv, vu, vf, qi, qv, qu, qf. */
void hexa_api_discrete(const hexa_target_t *t, double out[10]);

#endif
