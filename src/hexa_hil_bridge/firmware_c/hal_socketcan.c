/* SocketCAN port (Linux): CAN_RAW socket bound to one interface, error frames enabled, receive
 * time from the kernel (SO_TIMESTAMP). */
#define _DEFAULT_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include "hexa_hal.h"

static int can_send(hexa_hal_t *hal, const hexa_hal_frame_t *f)
{
    struct can_frame cf;
    ssize_t n;

    memset(&cf, 0, sizeof cf);
    cf.can_id = f->id & ((f->flags & HEXA_HAL_EXTENDED) ? CAN_EFF_MASK : CAN_SFF_MASK);
    if (f->flags & HEXA_HAL_EXTENDED) {
        cf.can_id |= CAN_EFF_FLAG;
    }
    if (f->flags & HEXA_HAL_REMOTE) {
        cf.can_id |= CAN_RTR_FLAG;
    }
    cf.can_dlc = (uint8_t)(f->len > 8 ? 8 : f->len);
    memcpy(cf.data, f->data, cf.can_dlc);
    n = send(hal->fd, &cf, sizeof cf, MSG_DONTWAIT);
    return n == (ssize_t)sizeof cf ? 0 : -1;
}

static int can_recv(hexa_hal_t *hal, hexa_hal_frame_t *f)
{
    struct canfd_frame cf;
    struct iovec iov;
    struct msghdr msg;
    char ctrl[CMSG_SPACE(sizeof(struct timeval))];
    struct cmsghdr *c;
    ssize_t n;

    iov.iov_base = &cf;
    iov.iov_len = sizeof cf;
    memset(&msg, 0, sizeof msg);
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = ctrl;
    msg.msg_controllen = sizeof ctrl;
    n = recvmsg(hal->fd, &msg, MSG_DONTWAIT);
    if (n < 0) {
        return (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) ? 0 : -1;
    }
    if (n != (ssize_t)CAN_MTU && n != (ssize_t)CANFD_MTU) {
        return -1;
    }
    memset(f, 0, sizeof *f);
    f->timestamp = hexa_hal_wall();
    for (c = CMSG_FIRSTHDR(&msg); c != NULL; c = CMSG_NXTHDR(&msg, c)) {
        if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_TIMESTAMP) {
            struct timeval tv;
            memcpy(&tv, CMSG_DATA(c), sizeof tv);
            f->timestamp = (double)tv.tv_sec + (double)tv.tv_usec * 1e-6;
        }
    }
    if (cf.can_id & CAN_ERR_FLAG) {
        f->flags |= HEXA_HAL_ERROR;
        f->id = cf.can_id & CAN_ERR_MASK;
    } else if (cf.can_id & CAN_EFF_FLAG) {
        f->flags |= HEXA_HAL_EXTENDED;
        f->id = cf.can_id & CAN_EFF_MASK;
    } else {
        f->id = cf.can_id & CAN_SFF_MASK;
    }
    if (cf.can_id & CAN_RTR_FLAG) {
        f->flags |= HEXA_HAL_REMOTE;
    }
    if (n == (ssize_t)CANFD_MTU) {
        f->flags |= HEXA_HAL_FD;
    }
    f->len = (uint8_t)(cf.len > HEXA_HAL_MAX_DATA ? HEXA_HAL_MAX_DATA : cf.len);
    f->dlc = f->len;
    memcpy(f->data, cf.data, f->len);
    return 1;
}

static void can_close(hexa_hal_t *hal)
{
    if (hal->fd >= 0) {
        (void)close(hal->fd);
        hal->fd = -1;
    }
}

int hexa_hal_socketcan_open(hexa_hal_t *hal, const char *channel, char *err, size_t errlen)
{
    struct sockaddr_can addr;
    struct ifreq ifr;
    can_err_mask_t mask = CAN_ERR_MASK;
    int one = 1;

    memset(hal, 0, sizeof *hal);
    hal->fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (hal->fd < 0) {
        (void)snprintf(err, errlen, "socket(PF_CAN): %s", strerror(errno));
        return -1;
    }
    memset(&ifr, 0, sizeof ifr);
    if (strlen(channel) >= sizeof ifr.ifr_name) {
        (void)snprintf(err, errlen, "interface name too long: %s", channel);
        can_close(hal);
        return -1;
    }
    strcpy(ifr.ifr_name, channel);
    if (ioctl(hal->fd, SIOCGIFINDEX, &ifr) < 0) {
        (void)snprintf(err, errlen, "no CAN interface %s: %s", channel, strerror(errno));
        can_close(hal);
        return -1;
    }
    (void)setsockopt(hal->fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &mask, sizeof mask);
    (void)setsockopt(hal->fd, SOL_SOCKET, SO_TIMESTAMP, &one, sizeof one);
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(hal->fd, (struct sockaddr *)&addr, sizeof addr) < 0) {
        (void)snprintf(err, errlen, "bind %s: %s", channel, strerror(errno));
        can_close(hal);
        return -1;
    }
    hal->send = can_send;
    hal->recv = can_recv;
    hal->close = can_close;
    return 0;
}
