/* Host side: hexa_config_t from "key = value" text (the executable's --config file, the ctypes
 * wrapper). Keys: rate_hz, initial_positions_rad / initial_positions_deg (six comma-separated
 * angles, or null: home), plant.<name>, firmware.<name>, faults.<name> with the names of
 * config/target_sim.yaml; null for the optional ones; true/false for faults.silent. */
#ifndef HEXA_CONFIG_H
#define HEXA_CONFIG_H

#include <stddef.h>

#include "hexa_firmware.h"

/* Set one key; 0, or -1 with a message in err. Unchanged on an error. */
int hexa_config_set(hexa_config_t *cfg, const char *key, const char *value, char *err,
                    size_t errlen);
/* Every "key = value" line of text ('#' comments, blank lines); 0, or -1 with a message naming
 * the line. Does not check the whole (hexa_config_check() does). */
int hexa_config_parse(hexa_config_t *cfg, const char *text, char *err, size_t errlen);
/* Change one faults.<name> knob of a running target, checked. */
int hexa_target_set_fault(hexa_target_t *t, const char *name, const char *value, char *err,
                          size_t errlen);

#endif
