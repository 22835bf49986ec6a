/* hexa_ipc port: the bus of hexa_hil_bridge/ipc_bus.py. A listening SOCK_SEQPACKET socket
 * "<pid>-<n>.sock" in the channel directory ($XDG_RUNTIME_DIR or the temp dir, then
 * "hexa-ipc-<channel>"), one connection to every other *.sock there (list refreshed every
 * 0.2 s); a frame is one packet "<dIBBB" (timestamp, id, flags, dlc, length; little-endian) +
 * data. Receiving takes every packet waiting on all connections and hands them out in
 * timestamp order, as IpcBus does. */
#define _DEFAULT_SOURCE
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/un.h>
#include <unistd.h>

#include "hexa_hal.h"

#define HEAD 15
#define REFRESH_S 0.2
#define SNDBUF (1 << 20)

static void put_u32(uint8_t *b, uint32_t v)
{
    int i;

    for (i = 0; i < 4; i++) {
        b[i] = (uint8_t)((v >> (8 * i)) & 0xFFu);
    }
}

static uint32_t get_u32(const uint8_t *b)
{
    return (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) | ((uint32_t)b[3] << 24);
}

/* The double's IEEE-754 bits, little-endian (the host's double is IEEE-754 binary64). */
static void put_f64(uint8_t *b, double d)
{
    uint64_t v;
    int i;

    memcpy(&v, &d, sizeof v);
    for (i = 0; i < 8; i++) {
        b[i] = (uint8_t)((v >> (8 * i)) & 0xFFu);
    }
}

static double get_f64(const uint8_t *b)
{
    uint64_t v = 0;
    double d;
    int i;

    for (i = 7; i >= 0; i--) {
        v = (v << 8) | b[i];
    }
    memcpy(&d, &v, sizeof d);
    return d;
}

static int ends_with(const char *s, const char *tail)
{
    size_t n = strlen(s), m = strlen(tail);

    return n >= m && strcmp(s + n - m, tail) == 0;
}

static void set_nonblocking(int fd)
{
    int fl = fcntl(fd, F_GETFL, 0);

    if (fl >= 0) {
        (void)fcntl(fd, F_SETFL, fl | O_NONBLOCK);
    }
}

static void close_out(hexa_hal_t *hal, int i)
{
    (void)close(hal->out_fd[i]);
    hal->n_out--;
    if (i != hal->n_out) {
        hal->out_fd[i] = hal->out_fd[hal->n_out];
        strcpy(hal->out_path[i], hal->out_path[hal->n_out]);
    }
}

static int listed(char list[][HEXA_HAL_PATH], int n, const char *path)
{
    int i;

    for (i = 0; i < n; i++) {
        if (strcmp(list[i], path) == 0) {
            return i;
        }
    }
    return -1;
}

/* The socket files now in the directory, without our own and without the known stale ones
 * (those are marked in refused_seen instead, so they never crowd out a live peer), at most
 * HEXA_HAL_MAX_PEERS. */
static int scan(hexa_hal_t *hal, char found[][HEXA_HAL_PATH])
{
    DIR *d = opendir(hal->dir);
    struct dirent *e;
    char path[HEXA_HAL_PATH];
    int n = 0, k;

    for (k = 0; k < hal->n_refused; k++) {
        hal->refused_seen[k] = 0;
    }
    if (d == NULL) {
        return 0;
    }
    while ((e = readdir(d)) != NULL && n < HEXA_HAL_MAX_PEERS) {
        if (!ends_with(e->d_name, ".sock")
            || snprintf(path, sizeof path, "%s/%s", hal->dir, e->d_name) >= (int)sizeof path
            || strcmp(path, hal->own) == 0) {
            continue;
        }
        k = listed(hal->refused, hal->n_refused, path);
        if (k >= 0) {
            hal->refused_seen[k] = 1;
            continue;
        }
        strcpy(found[n++], path);
    }
    (void)closedir(d);
    return n;
}

static void refresh(hexa_hal_t *hal)
{
    char(*found)[HEXA_HAL_PATH] = hal->found;
    double now = hexa_hal_monotonic();
    int n, i;

    if (now - hal->peers_at <= REFRESH_S) {
        return;
    }
    hal->peers_at = now;
    n = scan(hal, found);
    for (i = hal->n_out - 1; i >= 0; i--) {
        if (listed(found, n, hal->out_path[i]) < 0) {
            close_out(hal, i);
        }
    }
    for (i = 0; i < n && hal->n_out < HEXA_HAL_MAX_PEERS; i++) {
        struct sockaddr_un to;
        int fd, size = SNDBUF;

        if (listed(hal->out_path, hal->n_out, found[i]) >= 0) {
            continue;
        }
        memset(&to, 0, sizeof to);
        to.sun_family = AF_UNIX;
        strcpy(to.sun_path, found[i]);
        fd = socket(AF_UNIX, SOCK_SEQPACKET, 0);
        if (fd < 0) {
            continue;
        }
        (void)setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &size, sizeof size);
        set_nonblocking(fd); /* a peer whose backlog is full must not stall the cycle */
        if (connect(fd, (struct sockaddr *)&to, sizeof to) != 0) {
            int busy = errno == EAGAIN || errno == EWOULDBLOCK;

            (void)close(fd);
            if (!busy && hal->n_refused < HEXA_HAL_MAX_PEERS) { /* refused: its process has gone */
                hal->refused_seen[hal->n_refused] = 1;
                strcpy(hal->refused[hal->n_refused++], found[i]);
            }
            continue; /* busy: try again at the next refresh */
        }
        hal->out_fd[hal->n_out] = fd;
        strcpy(hal->out_path[hal->n_out++], found[i]);
    }
    for (i = hal->n_refused - 1; i >= 0; i--) { /* forget stale files that are gone */
        if (!hal->refused_seen[i]) {
            hal->n_refused--;
            strcpy(hal->refused[i], hal->refused[hal->n_refused]);
            hal->refused_seen[i] = hal->refused_seen[hal->n_refused];
        }
    }
}

static int ipc_send(hexa_hal_t *hal, const hexa_hal_frame_t *f)
{
    uint8_t buf[HEAD + HEXA_HAL_MAX_DATA];
    size_t len = f->len > HEXA_HAL_MAX_DATA ? HEXA_HAL_MAX_DATA : f->len;
    int i, rc = 0;

    put_f64(buf, f->timestamp);
    put_u32(buf + 8, f->id);
    buf[12] = f->flags;
    buf[13] = f->dlc;
    buf[14] = (uint8_t)len;
    memcpy(buf + HEAD, f->data, len);
    refresh(hal);
    for (i = hal->n_out - 1; i >= 0; i--) {
        if (send(hal->out_fd[i], buf, HEAD + len, MSG_DONTWAIT | MSG_NOSIGNAL) >= 0) {
            continue;
        }
        if (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS) {
            hal->dropped++; /* a peer that does not read loses the frame */
        } else if (errno == EPIPE || errno == ECONNRESET || errno == ECONNREFUSED) {
            close_out(hal, i); /* the peer has gone */
        } else {
            rc = -1;
        }
    }
    return rc;
}

static void drop_in(hexa_hal_t *hal, int i)
{
    (void)close(hal->in_fd[i]);
    hal->in_fd[i] = hal->in_fd[--hal->n_in];
}

/* Accept new connections, read every waiting packet into the batch, sort it by timestamp. */
static int take(hexa_hal_t *hal)
{
    struct pollfd pfd[HEXA_HAL_MAX_PEERS + 1];
    int i, n, rc = 0;

    for (;;) { /* new connections */
        int fd = accept(hal->fd, NULL, NULL);
        if (fd < 0) {
            break;
        }
        if (hal->n_in >= HEXA_HAL_MAX_PEERS) {
            (void)close(fd);
            continue;
        }
        set_nonblocking(fd);
        hal->in_fd[hal->n_in++] = fd;
    }
    for (i = 0; i < hal->n_in; i++) {
        pfd[i].fd = hal->in_fd[i];
        pfd[i].events = POLLIN;
        pfd[i].revents = 0;
    }
    n = hal->n_in;
    if (n == 0 || poll(pfd, (nfds_t)n, 0) <= 0) {
        return 0;
    }
    hal->batch_head = 0;
    hal->batch_count = 0;
    for (i = n - 1; i >= 0; i--) {
        if (pfd[i].revents == 0) {
            continue;
        }
        while (hal->batch_count < HEXA_HAL_BATCH) {
            uint8_t buf[HEAD + HEXA_HAL_MAX_DATA];
            hexa_hal_frame_t *f = &hal->batch[hal->batch_count];
            ssize_t got = recv(pfd[i].fd, buf, sizeof buf, MSG_DONTWAIT);
            size_t len;

            if (got < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) {
                break;
            }
            if (got <= 0) { /* the peer closed its end (or an error) */
                drop_in(hal, i);
                break;
            }
            if (got < HEAD) {
                rc = -1;
                continue;
            }
            memset(f, 0, sizeof *f);
            f->timestamp = get_f64(buf);
            f->id = get_u32(buf + 8);
            f->flags = buf[12];
            f->dlc = buf[13];
            len = buf[14];
            if (len > (size_t)got - HEAD) {
                len = (size_t)got - HEAD;
            }
            f->len = (uint8_t)len;
            memcpy(f->data, buf + HEAD, len);
            hal->batch_count++;
        }
    }
    for (i = 1; i < hal->batch_count; i++) { /* stable insertion sort by timestamp */
        hexa_hal_frame_t key = hal->batch[i];
        int j = i - 1;
        while (j >= 0 && hal->batch[j].timestamp > key.timestamp) {
            hal->batch[j + 1] = hal->batch[j];
            j--;
        }
        hal->batch[j + 1] = key;
    }
    return rc;
}

static int ipc_recv(hexa_hal_t *hal, hexa_hal_frame_t *f)
{
    if (hal->batch_count == 0 && take(hal) < 0 && hal->batch_count == 0) {
        return -1;
    }
    if (hal->batch_count == 0) {
        return 0;
    }
    *f = hal->batch[hal->batch_head++];
    hal->batch_count--;
    return 1;
}

static void ipc_close(hexa_hal_t *hal)
{
    while (hal->n_out > 0) {
        close_out(hal, hal->n_out - 1);
    }
    while (hal->n_in > 0) {
        drop_in(hal, hal->n_in - 1);
    }
    if (hal->fd >= 0) {
        (void)close(hal->fd);
        hal->fd = -1;
        if (hal->own[0] != '\0') {
            (void)unlink(hal->own);
            (void)rmdir(hal->dir); /* the last bus of the channel takes its directory along */
        }
    }
}

static int mkdirs(const char *path)
{
    char tmp[HEXA_HAL_PATH];
    size_t i;

    strcpy(tmp, path);
    for (i = 1; tmp[i] != '\0'; i++) {
        if (tmp[i] == '/') {
            tmp[i] = '\0';
            (void)mkdir(tmp, 0700);
            tmp[i] = '/';
        }
    }
    return (mkdir(tmp, 0700) == 0 || errno == EEXIST) ? 0 : -1;
}

/* tempfile.gettempdir(): TMPDIR, TEMP, TMP, else /tmp */
static const char *temp_dir(void)
{
    static const char *const names[] = {"TMPDIR", "TEMP", "TMP"};
    size_t i;

    for (i = 0; i < sizeof names / sizeof names[0]; i++) {
        const char *v = getenv(names[i]);
        if (v != NULL && v[0] != '\0') {
            return v;
        }
    }
    return "/tmp";
}

int hexa_hal_ipc_open(hexa_hal_t *hal, const char *channel, char *err, size_t errlen)
{
    const char *base = getenv("XDG_RUNTIME_DIR");
    struct sockaddr_un addr;
    int n;

    memset(hal, 0, sizeof *hal);
    hal->fd = -1;
    if (channel[0] == '\0' || strchr(channel, '/') != NULL || strcmp(channel, ".") == 0
        || strcmp(channel, "..") == 0) {
        (void)snprintf(err, errlen, "hexa_ipc channel must be a plain name, got '%s'", channel);
        return -1;
    }
    if (base == NULL || base[0] == '\0') {
        base = temp_dir();
    }
    if (snprintf(hal->dir, sizeof hal->dir, "%s/hexa-ipc-%s", base, channel)
        >= (int)sizeof hal->dir) {
        (void)snprintf(err, errlen, "hexa_ipc: channel path too long");
        return -1;
    }
    if (mkdirs(hal->dir) != 0) {
        (void)snprintf(err, errlen, "hexa_ipc: mkdir %s: %s", hal->dir, strerror(errno));
        return -1;
    }
    hal->fd = socket(AF_UNIX, SOCK_SEQPACKET, 0);
    if (hal->fd < 0) {
        (void)snprintf(err, errlen, "hexa_ipc: socket: %s", strerror(errno));
        return -1;
    }
    /* <pid>-<n>.sock, bound as <pid>-<n>.new (a name peers ignore), listening, then renamed:
     * a peer never finds the file before it accepts connections. Taken names: next n. */
    for (n = 0; n < 100; n++) {
        memset(&addr, 0, sizeof addr);
        addr.sun_family = AF_UNIX;
        if (snprintf(hal->own, sizeof hal->own, "%s/%ld-%d.sock", hal->dir, (long)getpid(), n)
                >= (int)sizeof addr.sun_path
            || snprintf(addr.sun_path, sizeof addr.sun_path, "%s/%ld-%d.new", hal->dir,
                        (long)getpid(), n) >= (int)sizeof addr.sun_path) {
            (void)snprintf(err, errlen, "hexa_ipc: socket path too long: %s", hal->own);
            hal->own[0] = '\0';
            ipc_close(hal);
            return -1;
        }
        if (access(hal->own, F_OK) == 0) {
            continue;
        }
        if (bind(hal->fd, (struct sockaddr *)&addr, sizeof addr) == 0) {
            break;
        }
        if (errno != EADDRINUSE) {
            (void)snprintf(err, errlen, "hexa_ipc: bind %s: %s", addr.sun_path, strerror(errno));
            hal->own[0] = '\0';
            ipc_close(hal);
            return -1;
        }
    }
    if (n == 100 || listen(hal->fd, 64) != 0 || rename(addr.sun_path, hal->own) != 0) {
        (void)snprintf(err, errlen, "hexa_ipc: cannot listen in %s", hal->dir);
        if (n < 100) {
            (void)unlink(addr.sun_path);
        }
        hal->own[0] = '\0';
        ipc_close(hal);
        return -1;
    }
    set_nonblocking(hal->fd);
    hal->peers_at = -1e9;
    hal->send = ipc_send;
    hal->recv = ipc_recv;
    hal->close = ipc_close;
    return 0;
}
