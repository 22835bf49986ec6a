/* Shared between the firmware's own source files; not part of its interface (hexa_firmware.h). */
#ifndef HEXA_FIRMWARE_INTERNAL_H
#define HEXA_FIRMWARE_INTERNAL_H

#include "hexa_firmware.h"

#define PROTOCOL_VERSION 2u
#define SLOT_HB 0

/* The rejection limit of a kind of error (0 CRC, 1 counter, 2 range) in the burst window. */
int32_t hexa_error_limit(const hexa_target_t *t, int kind);
/* The fault-injection knobs: 0 if valid, else -1 and *what says which. */
int hexa_faults_check(const hexa_faults_t *f, const char **what);

#endif
