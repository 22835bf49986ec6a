/* hexa_target: the simulated target (firmware + plant in C) on a CAN bus in real time, like
 * `python -m hexa_hil_bridge.target_sim` (README.md). */
#define _DEFAULT_SOURCE
#include <errno.h>
#include <math.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <unistd.h>

#include "hexa_config.h"
#include "hexa_firmware.h"
#include "hexa_hal.h"

#define PENDING_CAP 4096
#define HIST_BINS 100000 /* lateness histogram: 1 us bins up to 100 ms */
#define CONFIG_MAX 65536
#define CATCH_UP_CYCLES 25

static const char *const STATE_NAMES[] = {"BOOT", "IDLE", "ENABLED", "FAULT", "ESTOP"};
static const char *const REASONS[] = {"unknown_id", "length", "crc", "counter", "range", "version"};

/* Everything the program owns; the target's state is app.target (the one hexa_target_t). */
typedef struct {
    hexa_target_t target;
    hexa_hal_t hal;
    hexa_hal_frame_t pending[PENDING_CAP]; /* received, stamped after the current cycle */
    int pending_head, pending_count;
    hexa_frame_t out[HEXA_MAX_STEP_FRAMES];
    double period;
    long catch_up_limit;
    unsigned long frames_received, frames_sent, send_errors, receive_errors, error_frames;
    unsigned long future_stamped;
    int tec, rec, bus_off;
    /* real-time statistics */
    unsigned long cycles, missed, caught_up;
    double max_step_time, max_late;
    unsigned long hist[HIST_BINS];
    char config_text[CONFIG_MAX];
    char scheduling[256];
} app_t;

static app_t app;
static volatile sig_atomic_t stop_requested = 0;
/* --exit-with-parent: the process that started this one; once it is gone (getppid() changes:
 * the orphan was adopted), the target stops as on SIGTERM. A simulated target must not outlive
 * the test or runner that started it (one killed with SIGKILL leaves it running at FIFO). */
static pid_t exit_with_parent = 0;

static void on_signal(int signum)
{
    (void)signum;
    stop_requested = 1;
}

/* ------------------------------------------------------------------ one cycle */

static void error_frame(const hexa_hal_frame_t *f)
{
    unsigned long cls = f->id;
    int passive;

    app.error_frames++;
    if ((cls & 0x200ul) && f->len >= 8) { /* CAN_ERR_CNT: the controller's counters */
        app.tec = f->data[6];
        app.rec = f->data[7];
    }
    passive = (cls & 0x004ul) && f->len >= 2 && (f->data[1] & 0x30u); /* CRTL RX/TX_PASSIVE */
    app.bus_off = (cls & 0x040ul) || passive;
    hexa_target_set_bus_state(&app.target, app.tec, app.rec, app.bus_off);
}

/* target_sim.TargetSim.step(cycle_time): take the host frames stamped by this cycle's time (or
 * by another clock, later than now), run one cycle, send its frames stamped with its time. */
static void step(double cycle_time)
{
    hexa_target_t *t = &app.target;
    double wall = hexa_hal_wall();
    size_t n, i;

    while (app.pending_count < PENDING_CAP) {
        hexa_hal_frame_t *slot = &app.pending[(app.pending_head + app.pending_count) % PENDING_CAP];
        int r = app.hal.recv(&app.hal, slot);
        if (r == 0) {
            break;
        }
        if (r < 0) {
            app.receive_errors++;
            break;
        }
        app.pending_count++;
    }
    while (app.pending_count > 0) {
        const hexa_hal_frame_t *f = &app.pending[app.pending_head];
        hexa_octet_t octets[HEXA_HAL_MAX_DATA];
        unsigned flags = 0;
        int k;

        if (f->timestamp > cycle_time) {
            if (f->timestamp <= wall + app.period) {
                break; /* sent after this cycle's time: its own cycle takes it */
            }
            app.future_stamped++; /* not this clock: never held back */
        }
        app.pending_head = (app.pending_head + 1) % PENDING_CAP;
        app.pending_count--;
        if (f->flags & HEXA_HAL_ERROR) {
            error_frame(f);
            continue;
        }
        app.frames_received++;
        for (k = 0; k < f->len; k++) {
            octets[k] = HEXA_OCTET(f->data[k]);
        }
        flags |= (f->flags & HEXA_HAL_EXTENDED) ? HEXA_RX_FLAG_EXTENDED : 0u;
        flags |= (f->flags & HEXA_HAL_REMOTE) ? HEXA_RX_FLAG_REMOTE : 0u;
        (void)hexa_target_receive(t, f->id, flags, octets, f->len);
    }
    n = hexa_target_step(t, app.out, HEXA_MAX_STEP_FRAMES);
    for (i = 0; i < n; i++) {
        hexa_hal_frame_t f;
        memset(&f, 0, sizeof f);
        f.timestamp = cycle_time;
        f.id = app.out[i].id;
        f.len = (uint8_t)app.out[i].len;
        f.dlc = f.len;
        hexa_bytes_to_codec(f.data, app.out[i].data, f.len);
        if (app.hal.send(&app.hal, &f) == 0) {
            app.frames_sent++;
        } else {
            app.send_errors++;
        }
    }
}

/* ------------------------------------------------------------------ the real-time loop */

static void record_lateness(double late)
{
    long bin = (long)(late * 1e6);

    if (bin < 0) {
        bin = 0;
    }
    if (bin >= HIST_BINS) {
        bin = HIST_BINS - 1;
    }
    app.hist[bin]++;
    if (late > app.max_late) {
        app.max_late = late;
    }
}

/* target_sim.PeriodStats.percentile: the sorted sample at index int(q/100 n) (1 us bins). */
static double percentile(double q)
{
    unsigned long idx, seen = 0;
    long b;

    if (app.cycles == 0) {
        return 0.0;
    }
    idx = (unsigned long)(q / 100.0 * (double)app.cycles);
    if (idx >= app.cycles) {
        idx = app.cycles - 1;
    }
    for (b = 0; b < HIST_BINS; b++) {
        seen += app.hist[b];
        if (seen > idx) {
            return ((double)b + 0.5) * 1e-6;
        }
    }
    return app.max_late;
}

/* target_sim.TargetSim._loop: absolute deadlines t0 + k period; after a late wake-up the missed
 * cycles run back to back (up to catch_up_limit), beyond that they are skipped. */
static void run(double duration)
{
    double t0 = hexa_hal_monotonic();
    double end = duration > 0.0 ? t0 + duration : INFINITY;
    long long k = 0;

    while (!stop_requested) {
        double deadline = t0 + (double)k * app.period;
        double now = hexa_hal_monotonic(), late, started;
        long long behind;

        if (now >= end) {
            break;
        }
        while (deadline > now && !stop_requested) {
            hexa_hal_sleep_until(deadline < end ? deadline : end);
            now = hexa_hal_monotonic();
            if (now >= end) {
                break;
            }
        }
        if (stop_requested || now >= end) {
            break;
        }
        if (exit_with_parent != 0 && (k & 255) == 0 && getppid() != exit_with_parent) {
            fprintf(stderr, "hexa_target: the process that started it is gone: stopping\n");
            break;
        }
        late = now - deadline;
        behind = (long long)(late / app.period);
        if (behind > app.catch_up_limit) { /* too far behind: skip, simulated time lags */
            app.missed += (unsigned long)behind;
            k += behind;
            deadline += (double)behind * app.period;
            late -= (double)behind * app.period;
        } else if (behind > 0) {
            app.caught_up++; /* run now; the next deadline is past too: back to back */
        }
        record_lateness(late);
        started = now;
        /* this cycle's time on the wall clock, read now (a clock step moves it too) */
        step(hexa_hal_wall() - (hexa_hal_monotonic() - deadline));
        now = hexa_hal_monotonic() - started;
        if (now > app.max_step_time) {
            app.max_step_time = now;
        }
        app.cycles++;
        k++;
    }
}

static void realtime(int priority)
{
    const char *sw = getenv("HEXA_CONTROLLER_REALTIME");
    int off = sw != NULL && (strcmp(sw, "0") == 0 || strcmp(sw, "false") == 0
                             || strcmp(sw, "no") == 0 || strcmp(sw, "off") == 0);
    char why[160];
    int slack;

    if (priority > 0 && !off) {
        struct sched_param sp;
        memset(&sp, 0, sizeof sp);
        sp.sched_priority = priority;
        if (sched_setscheduler(0, SCHED_FIFO, &sp) == 0) {
            (void)snprintf(app.scheduling, sizeof app.scheduling, "SCHED_FIFO %d", priority);
            return;
        }
        (void)snprintf(why, sizeof why, "SCHED_FIFO %d not permitted (%s)", priority,
                       strerror(errno));
        fprintf(stderr, "hexa_target: %s: running with normal scheduling\n", why);
    } else if (priority > 0) {
        (void)snprintf(why, sizeof why, "SCHED_FIFO off (HEXA_CONTROLLER_REALTIME=0)");
    } else {
        (void)snprintf(why, sizeof why, "SCHED_FIFO off");
    }
    slack = prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL) == 0;
    (void)snprintf(app.scheduling, sizeof app.scheduling, "normal scheduling: %s; %s", why,
                   slack ? "timer slack 1 ns" : "default timer slack");
}

/* target_sim's --stats-file: the same keys (TargetSim.stats_dict), as JSON. */
static int write_stats(const char *path, int ipc)
{
    FILE *f = fopen(path, "w");
    char dropped[32];

    if (f == NULL) {
        return -1;
    }
    if (ipc) {
        (void)snprintf(dropped, sizeof dropped, "%lu", app.hal.dropped);
    } else {
        (void)snprintf(dropped, sizeof dropped, "null");
    }
    fprintf(f,
            "{\n  \"scheduling\": \"%s\",\n  \"cycles\": %lu,\n  \"lateness_p50_ms\": %.3f,\n"
            "  \"lateness_p99_ms\": %.3f,\n  \"lateness_max_ms\": %.3f,\n  \"caught_up\": %lu,\n"
            "  \"missed\": %lu,\n  \"longest_step_ms\": %.3f,\n  \"frames_sent\": %lu,\n"
            "  \"frames_received\": %lu,\n  \"send_errors\": %lu,\n  \"bus_dropped\": %s,\n"
            "  \"state\": \"%s\",\n  \"faults\": %lu\n}",
            app.scheduling, app.cycles, percentile(50.0) * 1e3, percentile(99.0) * 1e3,
            app.max_late * 1e3, app.caught_up, app.missed, app.max_step_time * 1e3,
            app.frames_sent, app.frames_received, app.send_errors, dropped,
            STATE_NAMES[app.target.state], (unsigned long)app.target.faults_word);
    return fclose(f) == 0 ? 0 : -1;
}

/* ------------------------------------------------------------------ command line */

static void usage(FILE *to)
{
    fprintf(to,
            "usage: hexa_target [--interface socketcan|hexa_ipc] [--channel NAME]\n"
            "                   [--config FILE] [--set KEY=VALUE]... [--rate HZ] [--duration S]\n"
            "                   [--catch-up-cycles N] [--realtime-priority N] [--print-config]\n"
            "                   [--stats-file JSON] [--exit-with-parent]\n"
            "                   [--rx-drop F] [--tx-drop F] [--tx-delay N] [--tx-bit-flip F]\n"
            "                   [--silent] [--stuck-axis A] [--encoder-noise AXIS:COUNTS]\n"
            "                   [--reboot-at S] [--seed N]\n"
            "Simulated hexa C2000 target (firmware + six drives, C) on a CAN bus.\n"
            "--config FILE: 'key = value' lines (python -m hexa_hil_bridge.c_target\n"
            "--write-config YAML FILE writes one from a target_sim YAML); --set overrides one key.\n"
            "Defaults: socketcan vcan0, config/target_sim.yaml's values, until SIGINT/SIGTERM.\n");
}

static int config_error(const char *msg)
{
    fprintf(stderr, "hexa_target: configuration error: %s\n", msg);
    return 2;
}

static int set_key(hexa_config_t *cfg, const char *key, const char *value)
{
    char err[400];

    if (hexa_config_set(cfg, key, value, err, sizeof err) != 0) {
        return config_error(err);
    }
    return 0;
}

static int read_config(hexa_config_t *cfg, const char *path)
{
    FILE *f = fopen(path, "r");
    size_t n;
    char err[480];

    if (f == NULL) {
        (void)snprintf(err, sizeof err, "%s: %s", path, strerror(errno));
        return config_error(err);
    }
    n = fread(app.config_text, 1, CONFIG_MAX - 1, f);
    app.config_text[n] = '\0';
    (void)fclose(f);
    if (n == CONFIG_MAX - 1) {
        (void)snprintf(err, sizeof err, "%s: larger than %d bytes", path, CONFIG_MAX - 1);
        return config_error(err);
    }
    if (hexa_config_parse(cfg, app.config_text, err, 400) != 0) {
        char msg[960];
        (void)snprintf(msg, sizeof msg, "%s: %s", path, err);
        return config_error(msg);
    }
    return 0;
}

static int parse_int(const char *text, long lo, long hi, long *out)
{
    char *end;

    errno = 0;
    *out = strtol(text, &end, 10);
    return end != text && *end == '\0' && errno == 0 && *out >= lo && *out <= hi ? 0 : -1;
}

/* "key = axis", or "key = null" for none (-1) */
static void print_axis(const char *key, int32_t axis)
{
    if (axis >= 0) {
        printf("%s = %ld\n", key, (long)axis);
    } else {
        printf("%s = null\n", key);
    }
}

static void print_config(const hexa_config_t *c)
{
    const hexa_plant_params_t *p = &c->plant;
    const hexa_fw_config_t *f = &c->firmware;
    const hexa_faults_t *x = &c->faults;

    printf("rate_hz = %.17g\ninitial_positions_rad = %.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n",
           c->rate_hz, c->initial_positions[0], c->initial_positions[1], c->initial_positions[2],
           c->initial_positions[3], c->initial_positions[4], c->initial_positions[5]);
    printf("plant.torque_constant = %.17g\nplant.gear_ratio = %.17g\nplant.rotor_inertia = %.17g\n"
           "plant.load_inertia = %.17g\nplant.viscous_friction = %.17g\n"
           "plant.coulomb_friction = %.17g\nplant.static_friction = %.17g\n"
           "plant.current_limit = %.17g\nplant.current_loop_tau = %.17g\n"
           "plant.winding_resistance = %.17g\n",
           p->torque_constant, p->gear_ratio, p->rotor_inertia, p->load_inertia,
           p->viscous_friction, p->coulomb_friction, p->static_friction, p->current_limit,
           p->current_loop_tau, p->winding_resistance);
    if (p->has_supply_voltage) {
        printf("plant.supply_voltage = %.17g\n", p->supply_voltage);
    } else {
        printf("plant.supply_voltage = null\n");
    }
    printf("plant.brake_torque = %.17g\nplant.counts_per_rev = %ld\n"
           "plant.velocity_filter_tau = %.17g\nplant.substeps = %ld\n",
           p->brake_torque, (long)p->counts_per_rev, p->velocity_filter_tau, (long)p->substeps);
    printf("firmware.boot_time = %.17g\nfirmware.heartbeat_timeout = %.17g\n"
           "firmware.command_timeout = %.17g\nfirmware.torque_limit = %.17g\n"
           "firmware.counter_max_gap = %ld\nfirmware.error_window = %.17g\n"
           "firmware.crc_error_limit = %ld\nfirmware.counter_error_limit = %ld\n"
           "firmware.range_error_limit = %ld\nfirmware.stall_torque = %.17g\n"
           "firmware.stall_velocity = %.17g\nfirmware.stall_time = %.17g\n"
           "firmware.encoder_max_speed = %.17g\n",
           f->boot_time, f->heartbeat_timeout, f->command_timeout, f->torque_limit,
           (long)f->counter_max_gap, f->error_window, (long)f->crc_error_limit,
           (long)f->counter_error_limit, (long)f->range_error_limit, f->stall_torque,
           f->stall_velocity, f->stall_time, f->encoder_max_speed);
    if (f->status_period > 0.0) {
        printf("firmware.status_period = %.17g\n", f->status_period);
    } else {
        printf("firmware.status_period = null\n");
    }
    if (f->effort_period > 0.0) {
        printf("firmware.effort_period = %.17g\n", f->effort_period);
    } else {
        printf("firmware.effort_period = null\n");
    }
    printf("faults.rx_drop = %.17g\nfaults.tx_drop = %.17g\nfaults.tx_delay_cycles = %ld\n"
           "faults.tx_bit_flip = %.17g\nfaults.silent = %s\n",
           x->rx_drop, x->tx_drop, (long)x->tx_delay_cycles, x->tx_bit_flip,
           x->silent ? "true" : "false");
    print_axis("faults.stuck_axis", x->stuck_axis);
    print_axis("faults.dead_axis", x->dead_axis);
    print_axis("faults.encoder_noise_axis", x->encoder_noise_axis);
    printf("faults.encoder_noise_counts = %ld\n", (long)x->encoder_noise_counts);
    if (x->has_reboot_at) {
        printf("faults.reboot_at = %.17g\n", x->reboot_at);
    } else {
        printf("faults.reboot_at = null\n");
    }
    printf("faults.seed = %llu\n", (unsigned long long)x->seed);
}

int main(int argc, char **argv)
{
    static hexa_config_t cfg;
    const char *interface = "socketcan", *channel = "vcan0", *what = "", *stats_file = NULL;
    double duration = 0.0, watchdog, total;
    long catch_up = CATCH_UP_CYCLES, priority = 0, v;
    int i, rc, print_only = 0;
    char err[400];
    struct sigaction sa;
    hexa_target_t *t = &app.target;
    unsigned long rejected = 0;

    hexa_config_defaults(&cfg);
    for (i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *val = i + 1 < argc ? argv[i + 1] : NULL;
        int flag_only = strcmp(a, "--silent") == 0 || strcmp(a, "--print-config") == 0
                        || strcmp(a, "--exit-with-parent") == 0 || strcmp(a, "--help") == 0
                        || strcmp(a, "-h") == 0;

        if (!flag_only && val == NULL) {
            (void)snprintf(err, sizeof err, "%s needs a value", a);
            return config_error(err);
        }
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            usage(stdout);
            return 0;
        } else if (strcmp(a, "--silent") == 0) {
            rc = set_key(&cfg, "faults.silent", "true");
        } else if (strcmp(a, "--exit-with-parent") == 0) {
            exit_with_parent = getppid();
            rc = 0;
        } else if (strcmp(a, "--print-config") == 0) {
            print_only = 1;
            rc = 0;
        } else if (strcmp(a, "--interface") == 0) {
            interface = val;
            rc = 0;
        } else if (strcmp(a, "--channel") == 0) {
            channel = val;
            rc = 0;
        } else if (strcmp(a, "--config") == 0) {
            rc = read_config(&cfg, val);
        } else if (strcmp(a, "--set") == 0) {
            char kv[400];
            char *eq;
            (void)snprintf(kv, sizeof kv, "%s", val);
            eq = strchr(kv, '=');
            if (eq == NULL) {
                return config_error("--set needs KEY=VALUE");
            }
            *eq = '\0';
            rc = set_key(&cfg, kv, eq + 1);
        } else if (strcmp(a, "--stats-file") == 0) {
            stats_file = val;
            rc = 0;
        } else if (strcmp(a, "--rate") == 0) {
            rc = set_key(&cfg, "rate_hz", val);
        } else if (strcmp(a, "--duration") == 0) {
            char *end;
            duration = strtod(val, &end);
            rc = (end == val || *end != '\0' || !isfinite(duration))
                     ? config_error("--duration: must be a number of seconds") : 0;
        } else if (strcmp(a, "--catch-up-cycles") == 0) {
            rc = parse_int(val, 0, 10000, &catch_up) != 0
                     ? config_error("catch_up_cycles must be an integer in 0..10000") : 0;
        } else if (strcmp(a, "--realtime-priority") == 0) {
            rc = parse_int(val, 0, 99, &priority) != 0
                     ? config_error("--realtime-priority: priority must be an integer in 0..99")
                     : 0;
        } else if (strcmp(a, "--rx-drop") == 0) {
            rc = set_key(&cfg, "faults.rx_drop", val);
        } else if (strcmp(a, "--tx-drop") == 0) {
            rc = set_key(&cfg, "faults.tx_drop", val);
        } else if (strcmp(a, "--tx-delay") == 0) {
            rc = set_key(&cfg, "faults.tx_delay_cycles", val);
        } else if (strcmp(a, "--tx-bit-flip") == 0) {
            rc = set_key(&cfg, "faults.tx_bit_flip", val);
        } else if (strcmp(a, "--stuck-axis") == 0) {
            rc = set_key(&cfg, "faults.stuck_axis", val);
        } else if (strcmp(a, "--reboot-at") == 0) {
            rc = set_key(&cfg, "faults.reboot_at", val);
        } else if (strcmp(a, "--seed") == 0) {
            rc = set_key(&cfg, "faults.seed", val);
        } else if (strcmp(a, "--encoder-noise") == 0) {
            char buf[64];
            char *colon;
            (void)snprintf(buf, sizeof buf, "%s", val);
            colon = strchr(buf, ':');
            if (colon == NULL) {
                return config_error("--encoder-noise: expected AXIS:COUNTS");
            }
            *colon = '\0';
            rc = set_key(&cfg, "faults.encoder_noise_axis", buf);
            if (rc == 0) {
                rc = set_key(&cfg, "faults.encoder_noise_counts", colon + 1);
            }
        } else {
            usage(stderr);
            (void)snprintf(err, sizeof err, "unknown option %s", a);
            return config_error(err);
        }
        if (rc != 0) {
            return rc;
        }
        if (!flag_only) {
            i++;
        }
    }
    if (hexa_target_init(t, &cfg, &what) != 0) {
        return config_error(what);
    }
    if (print_only) {
        print_config(&cfg);
        return 0;
    }
    app.period = 1.0 / cfg.rate_hz;
    watchdog = cfg.firmware.command_timeout < cfg.firmware.heartbeat_timeout
                   ? cfg.firmware.command_timeout : cfg.firmware.heartbeat_timeout;
    v = (long)(0.5 * watchdog / app.period);
    app.catch_up_limit = catch_up < v ? catch_up : v;
    /* handlers first: a SIGINT while the port opens must still close it (no stale file) */
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    (void)sigemptyset(&sa.sa_mask);
    (void)sigaction(SIGINT, &sa, NULL);
    (void)sigaction(SIGTERM, &sa, NULL);
    if (strcmp(interface, "socketcan") == 0) {
        rc = hexa_hal_socketcan_open(&app.hal, channel, err, sizeof err);
    } else if (strcmp(interface, "hexa_ipc") == 0) {
        rc = hexa_hal_ipc_open(&app.hal, channel, err, sizeof err);
    } else {
        (void)snprintf(err, sizeof err, "unknown interface (socketcan or hexa_ipc)");
        rc = -1;
    }
    if (rc != 0) {
        fprintf(stderr, "hexa_target: cannot open %s %s: %s\n", interface, channel, err);
        return 2;
    }
    realtime((int)priority);
    run(duration);
    app.hal.close(&app.hal);
    for (i = 0; i < HEXA_NUM_REJECT_REASONS; i++) {
        rejected += t->rejections[i];
    }
    total = hexa_target_time(t);
    printf("hexa_target: %lld cycles (%.2f s simulated at %g Hz), frames sent %lu, received %lu, "
           "rejected %lu (%s %lu, %s %lu, %s %lu, %s %lu, %s %lu, %s %lu), send errors %lu, "
           "state %s, faults 0x%04X, boot_count %lu; ",
           (long long)t->cycle, total, cfg.rate_hz, app.frames_sent, app.frames_received,
           rejected, REASONS[0], (unsigned long)t->rejections[0], REASONS[1],
           (unsigned long)t->rejections[1], REASONS[2], (unsigned long)t->rejections[2],
           REASONS[3], (unsigned long)t->rejections[3], REASONS[4],
           (unsigned long)t->rejections[4], REASONS[5], (unsigned long)t->rejections[5],
           app.send_errors, STATE_NAMES[t->state], (unsigned)t->faults_word,
           (unsigned long)t->boot_count);
    if (app.cycles == 0) {
        printf("no real-time cycles");
    } else {
        printf("lateness p50 %.3f ms, p99 %.3f ms, max %.3f ms, caught up %lu, missed %lu, "
               "longest step %.0f us",
               percentile(50.0) * 1e3, percentile(99.0) * 1e3, app.max_late * 1e3,
               app.caught_up, app.missed, app.max_step_time * 1e6);
    }
    printf("; %s\n", app.scheduling);
    (void)fflush(stdout);
    if (stats_file != NULL && write_stats(stats_file, strcmp(interface, "hexa_ipc") == 0) != 0) {
        fprintf(stderr, "hexa_target: cannot write %s: %s\n", stats_file, strerror(errno));
        return 1;
    }
    return 0;
}
