/* Thin HAL of the executable: a CAN port (send, non-blocking receive, close) and time.
 * Implementations: hal_socketcan.c (Linux SocketCAN), hal_ipc.c (the hexa_ipc bus of
 * hexa_hil_bridge/ipc_bus.py). On the real board this is the CAN mailbox driver and the
 * control-interrupt timer (README.md). */
#ifndef HEXA_HAL_H
#define HEXA_HAL_H

#include <stddef.h>
#include <stdint.h>

#define HEXA_HAL_EXTENDED 1u
#define HEXA_HAL_REMOTE 2u
#define HEXA_HAL_ERROR 4u
#define HEXA_HAL_FD 8u
#define HEXA_HAL_MAX_DATA 64
#define HEXA_HAL_MAX_PEERS 64
#define HEXA_HAL_PATH 108
#define HEXA_HAL_BATCH 512

typedef struct {
    double timestamp; /* [s] wall clock (time.time()): the sender's stamp or the receive time */
    uint32_t id;      /* without flag bits */
    uint8_t flags;    /* HEXA_HAL_* */
    uint8_t dlc;
    uint8_t len;
    uint8_t data[HEXA_HAL_MAX_DATA];
} hexa_hal_frame_t;

typedef struct hexa_hal {
    /* 0 sent; -1 not sent (counted as a send error) */
    int (*send)(struct hexa_hal *hal, const hexa_hal_frame_t *frame);
    /* 1 a frame was read, 0 none waiting, -1 a receive error */
    int (*recv)(struct hexa_hal *hal, hexa_hal_frame_t *frame);
    void (*close)(struct hexa_hal *hal);
    int fd; /* socketcan: the CAN_RAW socket; hexa_ipc: the listening socket */
    unsigned long dropped; /* frames a full peer could not take (hexa_ipc) */
    /* hexa_ipc: one connection to every other socket file, the accepted ones, stale files */
    char dir[HEXA_HAL_PATH], own[HEXA_HAL_PATH];
    char out_path[HEXA_HAL_MAX_PEERS][HEXA_HAL_PATH];
    int out_fd[HEXA_HAL_MAX_PEERS];
    int n_out;
    char refused[HEXA_HAL_MAX_PEERS][HEXA_HAL_PATH];
    int refused_seen[HEXA_HAL_MAX_PEERS]; /* scratch: still in the directory at this scan */
    int n_refused;
    int in_fd[HEXA_HAL_MAX_PEERS];
    int n_in;
    double peers_at;
    char found[HEXA_HAL_MAX_PEERS][HEXA_HAL_PATH]; /* scratch of the directory scan */
    /* hexa_ipc: packets read at once, handed out in timestamp order */
    hexa_hal_frame_t batch[HEXA_HAL_BATCH];
    int batch_head, batch_count;
} hexa_hal_t;

/* Open a port; 0, or -1 with a message in err. */
int hexa_hal_socketcan_open(hexa_hal_t *hal, const char *channel, char *err, size_t errlen);
int hexa_hal_ipc_open(hexa_hal_t *hal, const char *channel, char *err, size_t errlen);

/* Time: CLOCK_MONOTONIC and the wall clock [s]; sleep until a monotonic time (absolute;
 * returns early on a signal). */
double hexa_hal_monotonic(void);
double hexa_hal_wall(void);
void hexa_hal_sleep_until(double monotonic);

#endif
