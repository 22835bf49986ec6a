#!/usr/bin/env bash
# Run a command inside User-Mode Linux (UML) with a real SocketCAN bus, vcan0.
#
#   tools/uml_vcan_run.sh [--timeout SECONDS] [--mem SIZE] [--verbose] [--] CMD [ARGS...]
#
# The host kernel has no CAN support (no AF_CAN, no vcan; see docs docs/architecture.md §3), so this
# boots Debian's UML kernel (/usr/bin/linux.uml, package user-mode-linux) with the host's own
# files as its root file system (hostfs, read-write), loads the CAN modules, creates vcan0 (with
# the CAN FD MTU of 72) and runs CMD there, in the caller's working directory and with the
# caller's exported environment (so `source tools/env.sh` done before, or inside CMD, works).
# Inside, /proc, /sys, /dev, /dev/shm, /dev/pts and /tmp are the guest's own (tmpfs on /tmp).
#
# CMD's output appears live (UML's console is this script's stdout), and this script exits with
# CMD's exit status, or with 125 and a message on stderr when UML is missing, does not boot, times
# out (--timeout, default 600 s: the UML process group started here is killed) or ends without
# writing CMD's status.
#
# Installs nothing: tools/install_uml.sh (make uml) installs user-mode-linux, kmod and iproute2.
#
# Environment knobs: UML_KERNEL (default /usr/bin/linux.uml), UML_MODULES_DIR (default
# /usr/lib/uml/modules/<kernel version>), UML_WORK_BASE (where the temporary directory goes,
# default /var/tmp; must be on a real file system, not under /tmp, which the guest covers).
set -uo pipefail

PROG="uml_vcan_run"
EXIT_INFRA=125   # our own failures (as in `git bisect run`, 125 = "could not test")

die() { echo "$PROG: error: $*" >&2; exit "$EXIT_INFRA"; }
note() { echo "$PROG: $*" >&2; }

usage() {
    sed -n '2,4p' "$0" | sed 's/^# \{0,1\}//'
}

# ---------------------------------------------------------------- options
TIMEOUT=600
MEM="${UML_MEM:-1G}"
VERBOSE=0
while [[ $# -gt 0 ]]; do
    case "$1" in
        --timeout) [[ $# -ge 2 ]] || die "--timeout needs SECONDS"; TIMEOUT="$2"; shift 2 ;;
        --timeout=*) TIMEOUT="${1#*=}"; shift ;;
        --mem) [[ $# -ge 2 ]] || die "--mem needs a size like 1G"; MEM="$2"; shift 2 ;;
        --mem=*) MEM="${1#*=}"; shift ;;
        --verbose) VERBOSE=1; shift ;;
        -h|--help) usage; exit 0 ;;
        --) shift; break ;;
        -*) die "unknown option $1 (see --help)" ;;
        *) break ;;
    esac
done
[[ $# -ge 1 ]] || { usage >&2; die "no command given"; }
[[ "$TIMEOUT" =~ ^[0-9]+$ && "$TIMEOUT" -gt 0 ]] || die "--timeout wants a positive integer, got '$TIMEOUT'"
[[ "$MEM" =~ ^[0-9]+[KMG]?$ ]] || die "--mem wants a size like 512M or 1G, got '$MEM'"

# ---------------------------------------------------------------- what UML needs
UML_KERNEL="${UML_KERNEL:-/usr/bin/linux.uml}"
if [[ ! -x "$UML_KERNEL" ]]; then
    note "User-Mode Linux is not installed ($UML_KERNEL is missing). Install it with:"
    note "    sudo apt-get update && sudo apt-get install -y user-mode-linux kmod iproute2"
    note "or: make uml   (runs tools/install_uml.sh)"
    exit "$EXIT_INFRA"
fi
for tool in insmod ip mount; do
    PATH="$PATH:/usr/sbin:/sbin" command -v "$tool" >/dev/null \
        || die "'$tool' is missing (apt-get install -y kmod iproute2)"
done

# The modules must match the kernel's version exactly (insmod refuses others).
UML_VERSION="$("$UML_KERNEL" --version 2>/dev/null | head -n1 | tr -d '[:space:]')"
[[ -n "$UML_VERSION" ]] || die "could not read the version of $UML_KERNEL (--version printed nothing)"
MODULES_DIR="${UML_MODULES_DIR:-/usr/lib/uml/modules/$UML_VERSION}"
[[ -d "$MODULES_DIR" ]] || die "no module directory $MODULES_DIR for UML kernel $UML_VERSION (reinstall user-mode-linux)"
# Dependency order: can-dev and can first; can-raw needs can, vcan needs can-dev.
MODULES=(drivers/net/can/dev/can-dev.ko net/can/can.ko net/can/can-raw.ko drivers/net/can/vcan.ko)
for m in "${MODULES[@]}"; do
    [[ -f "$MODULES_DIR/kernel/$m" ]] || die "module $MODULES_DIR/kernel/$m is missing"
done

# The guest sees the host's files at the same paths, except what it mounts itself.
CALLER_PWD="$(pwd -P)"
GUEST_TMPFS_TMP=1
case "$CALLER_PWD/" in
    /tmp/*) GUEST_TMPFS_TMP=0
            note "working directory is under /tmp: the guest keeps the host's /tmp (no tmpfs there)" ;;
    /proc/*|/sys/*|/dev/*) die "cannot run from $CALLER_PWD (the guest mounts its own there)" ;;
esac

# Our temporary directory: holds the init script, the caller's environment, CMD's exit status
# and UML's own run-time directory. It must stay visible in the guest, so not under /tmp.
WORK_BASE="${UML_WORK_BASE:-/var/tmp}"
case "$(cd "$WORK_BASE" 2>/dev/null && pwd -P)/" in
    /tmp/*|/dev/*|/proc/*|/sys/*|/) die "UML_WORK_BASE=$WORK_BASE must be on a real file system outside /tmp" ;;
esac
WORK="$(mktemp -d "$WORK_BASE/uml-vcan.XXXXXXXX")" || die "cannot create a directory in $WORK_BASE"
chmod 700 "$WORK"
UML_PID=""
SLEEP_PID=""
cleanup() {
    if [[ -n "$UML_PID" ]]; then
        kill_uml
    fi
    [[ -z "$SLEEP_PID" ]] || kill "$SLEEP_PID" 2>/dev/null
    rm -rf -- "$WORK"
}
# Kill the UML process we started and its helper processes (it runs in its own process group,
# made by setsid, whose id is its PID; nothing else is in that group).
kill_uml() {
    kill -TERM -- "-$UML_PID" 2>/dev/null
    for _ in 1 2 3 4 5 6 7 8 9 10; do
        kill -0 "$UML_PID" 2>/dev/null || break
        sleep 0.2
    done
    kill -KILL -- "-$UML_PID" 2>/dev/null
    wait "$UML_PID" 2>/dev/null
    UML_PID=""
}
trap cleanup EXIT
trap 'note "interrupted"; exit 130' INT TERM HUP

# UML keeps the guest's RAM in a file it creates in $TMPDIR (then /dev/shm or /tmp); it needs
# about MEM of free space and a file system that allows PROT_EXEC mappings. Prefer /dev/shm when
# it is big enough, else our temporary directory on the real file system.
mem_kib() {
    local n="${1%[KMG]}"
    case "$1" in *K) echo "$n" ;; *M) echo $((n * 1024)) ;; *G) echo $((n * 1024 * 1024)) ;;
        *) echo $((n / 1024)) ;; esac
}
free_kib() { df -Pk "$1" 2>/dev/null | awk 'NR == 2 { print $4 }'; }
NEED_KIB=$(( $(mem_kib "$MEM") + 256 * 1024 ))
UML_TMPDIR=""
shm_free="$(free_kib /dev/shm)"
if [[ -d /dev/shm && -w /dev/shm && "${shm_free:-0}" -ge "$NEED_KIB" ]] \
        && ! grep -qE '^[^ ]+ /dev/shm [^ ]+ [^ ]*noexec' /proc/mounts; then
    UML_TMPDIR=/dev/shm
else
    work_free="$(free_kib "$WORK")"
    [[ "${work_free:-0}" -ge "$NEED_KIB" ]] \
        || die "no room for the guest's ${MEM} of RAM: /dev/shm has ${shm_free:-0} KiB free, $WORK_BASE ${work_free:-0} KiB"
    UML_TMPDIR="$WORK"
fi

# ---------------------------------------------------------------- the caller's environment
# Every exported variable, as `export NAME=VALUE` lines quoted for bash (values may hold any
# character). Left out: what describes this shell or host process rather than the command's
# setting (PWD, SHLVL, ...), and the temporary-directory variables, which point at the guest's
# /tmp inside. The file stays in our mode-700 directory and is deleted at the end.
{
    while IFS= read -r name; do
        case "$name" in
            PWD|OLDPWD|SHLVL|_|BASHOPTS|SHELLOPTS|BASH_*|TMPDIR|TMP|TEMP|TERM|COLUMNS|LINES) continue ;;
        esac
        [[ "$name" =~ ^[A-Za-z_][A-Za-z0-9_]*$ ]] || continue
        printf 'export %s=%q\n' "$name" "${!name}"
    done < <(compgen -e)
    echo "export TMPDIR=/tmp"
    echo "export TERM=dumb"
} > "$WORK/env.sh"
# The command itself, as a bash array.
{
    printf 'CMD=('
    printf '%q ' "$@"
    printf ')\n'
} > "$WORK/cmd.sh"

# ---------------------------------------------------------------- the guest's init (PID 1)
# Runs as PID 1: it must never exit (the kernel would panic), so every path ends in poweroff.
STATUS="$WORK/status"
cat > "$WORK/init.sh" <<EOF
#!/bin/bash
# Generated by tools/uml_vcan_run.sh: init of the User-Mode Linux guest.
export PATH=/usr/sbin:/usr/bin:/sbin:/bin
WORK=$(printf '%q' "$WORK")
STATUS=$(printf '%q' "$STATUS")
MODULES_DIR=$(printf '%q' "$MODULES_DIR")
CALLER_PWD=$(printf '%q' "$CALLER_PWD")
GUEST_TMPFS_TMP=$GUEST_TMPFS_TMP
MODULES=(${MODULES[*]})
# Output goes to a tty: no \\r before every \\n.
stty -onlcr 2>/dev/null
say() { echo "[$PROG guest] \$*"; }
halt_guest() {
    sync
    poweroff -f >/dev/null 2>&1
    # systemd's poweroff may refuse without systemd running: ask the kernel directly.
    echo o > /proc/sysrq-trigger
    sleep 10
}
fail() { say "setup failed: \$*"; halt_guest; }

mountpoint -q /proc || mount -t proc proc /proc || fail "mount /proc"
mountpoint -q /sys || mount -t sysfs sysfs /sys || fail "mount /sys"
# Usually the kernel has mounted devtmpfs on /dev already (CONFIG_DEVTMPFS_MOUNT).
grep -q '^[^ ]* /dev devtmpfs ' /proc/mounts || mount -t devtmpfs devtmpfs /dev || fail "mount /dev"
mkdir -p /dev/shm /dev/pts
mount -t tmpfs -o mode=1777 tmpfs /dev/shm || fail "mount /dev/shm"
mount -t devpts -o gid=5,mode=620,ptmxmode=666 devpts /dev/pts 2>/dev/null
if [[ \$GUEST_TMPFS_TMP == 1 ]]; then
    mount -t tmpfs -o mode=1777 tmpfs /tmp || fail "mount /tmp"
fi
hostname uml-vcan 2>/dev/null
ip link set dev lo up || fail "ip link set lo up"

for m in "\${MODULES[@]}"; do
    insmod "\$MODULES_DIR/kernel/\$m" || fail "insmod \$m"
done
ip link add dev vcan0 type vcan || fail "ip link add vcan0"
ip link set dev vcan0 mtu 72 || fail "ip link set vcan0 mtu 72 (CAN FD)"
ip link set up dev vcan0 || fail "ip link set up vcan0"

source "\$WORK/cmd.sh"
read -r uptime _ < /proc/uptime
say "vcan0 up after \${uptime} s of guest uptime; running: \${CMD[*]}"
cd "\$CALLER_PWD" || fail "cd \$CALLER_PWD"
source "\$WORK/env.sh"
# A subshell, so that CMD cannot replace or end PID 1.
( "\${CMD[@]}" )
rc=\$?
echo "\$rc" > "\$STATUS.part" && mv "\$STATUS.part" "\$STATUS"
read -r uptime _ < /proc/uptime
say "command exited with status \$rc at \${uptime} s of guest uptime"
halt_guest
EOF
chmod 755 "$WORK/init.sh"

# ---------------------------------------------------------------- FPU state shim
# Debian bookworm's UML (6.1) moves a guest thread's FPU/vector registers in and out of its host
# process with PTRACE_GETREGSET/SETREGSET(NT_X86_XSTATE) and a fixed 832-byte buffer (x87, SSE,
# AVX). Hosts with more XSAVE state (AVX-512, AMX, PKRU: this one has 10752 bytes) refuse a
# SETREGSET that is not exactly their full size (EFAULT), and UML dies at once with
# "userspace - ptrace set fp regs failed, errno = 14" and "Attempted to kill init!". Newer
# kernels size the buffer from the host; for this one, a small LD_PRELOAD library wraps libc's
# ptrace() in the UML process: reads fetch the full host state into a shadow buffer kept per UML
# buffer and hand UML its 832 bytes; writes put UML's 832 bytes over that shadow and store the
# whole, so AVX-512/AMX registers of guest threads sharing a host process are not mixed up.
# On hosts whose XSAVE size is 832 bytes it passes everything through. Built here, per run
# (about 0.1 s), when a C compiler is present; UML_XSTATE_SHIM=0 turns it off.
build_xstate_shim() {
    local src="$WORK/xstate_shim.c" out="$WORK/xstate_shim.so"
    cat > "$src" <<'CEOF'
/* Generated by tools/uml_vcan_run.sh: LD_PRELOAD shim for UML 6.1's fixed-size xstate ptrace. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <elf.h>
#include <errno.h>
#include <stdarg.h>
#include <stdint.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/ptrace.h>
#include <sys/syscall.h>
#include <sys/types.h>
#include <sys/uio.h>
#include <unistd.h>

#ifndef NT_X86_XSTATE
#define NT_X86_XSTATE 0x202
#endif
#define PROBE_LEN (64 * 1024)
#define SLOTS 16384

static long (*real_ptrace)(enum __ptrace_request, pid_t, void *, void *);
static size_t host_len;          /* the host's full XSAVE size; 0 = not known yet */
static void *scratch;            /* PROBE_LEN bytes for probes and unshadowed writes */
static struct slot { void *key; void *buf; } slots[SLOTS];
static int lock;

__attribute__((constructor)) static void init(void)
{
    real_ptrace = (long (*)(enum __ptrace_request, pid_t, void *, void *))dlsym(RTLD_NEXT, "ptrace");
    scratch = mmap(NULL, PROBE_LEN, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
}

static long sys_regset(long req, pid_t pid, void *buf, size_t len, size_t *got)
{
    struct iovec iov = { buf, len };
    long r = syscall(SYS_ptrace, req, (long)pid, (long)NT_X86_XSTATE, (long)&iov);
    if (got) *got = iov.iov_len;
    return r;
}

/* Shadow buffer for the caller's buffer at key (create: allocate if missing). */
static void *shadow(void *key, int create)
{
    size_t h = ((uintptr_t)key >> 4) * 2654435761u;
    for (size_t i = 0; i < SLOTS; i++) {
        struct slot *s = &slots[(h + i) % SLOTS];
        if (s->key == key) return s->buf;
        if (s->key == NULL) {
            if (!create) return NULL;
            void *b = mmap(NULL, host_len, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
            if (b == MAP_FAILED) return NULL;
            s->buf = b;
            s->key = key;
            return b;
        }
    }
    return NULL;
}

long ptrace(enum __ptrace_request req, ...)
{
    va_list ap;
    va_start(ap, req);
    pid_t pid = va_arg(ap, pid_t);
    void *addr = va_arg(ap, void *);
    void *data = va_arg(ap, void *);
    va_end(ap);

    if ((req != PTRACE_GETREGSET && req != PTRACE_SETREGSET) || (uintptr_t)addr != NT_X86_XSTATE
            || data == NULL || scratch == MAP_FAILED)
        return real_ptrace(req, pid, addr, data);
    if (__atomic_exchange_n(&lock, 1, __ATOMIC_ACQUIRE))
        return real_ptrace(req, pid, addr, data);  /* never expected: no nesting */

    struct iovec *iov = data;
    long r;
    if (host_len == 0) {
        size_t got = 0;
        if (sys_regset(PTRACE_GETREGSET, pid, scratch, PROBE_LEN, &got) == 0 && got > 0)
            host_len = got;
    }
    if (host_len == 0 || iov->iov_len >= host_len) {
        r = real_ptrace(req, pid, addr, data);
    } else if (req == PTRACE_GETREGSET) {
        void *s = shadow(iov->iov_base, 1);
        if (s == NULL) s = scratch;
        size_t got = 0;
        r = sys_regset(PTRACE_GETREGSET, pid, s, host_len, &got);
        if (r == 0) {
            size_t n = got < iov->iov_len ? got : iov->iov_len;
            memcpy(iov->iov_base, s, n);
            iov->iov_len = n;
        }
    } else {
        void *s = shadow(iov->iov_base, 0);
        r = 0;
        if (s == NULL) {
            s = scratch;
            r = sys_regset(PTRACE_GETREGSET, pid, s, host_len, NULL);
        }
        if (r == 0) {
            memcpy(s, iov->iov_base, iov->iov_len);
            r = sys_regset(PTRACE_SETREGSET, pid, s, host_len, NULL);
        }
    }
    int e = errno;
    __atomic_store_n(&lock, 0, __ATOMIC_RELEASE);
    errno = e;
    return r;
}
CEOF
    "$CC" -O2 -shared -fPIC -o "$out" "$src" -ldl || return 1
    echo "$out"
}
PRELOAD=""
if [[ "${UML_XSTATE_SHIM:-1}" != 0 ]]; then
    CC="${CC:-cc}"
    if command -v "$CC" >/dev/null; then
        PRELOAD="$(build_xstate_shim)" || die "could not compile the FPU state shim with $CC"
    elif grep -qwE 'avx512f|amx_tile|pku' /proc/cpuinfo; then
        note "warning: no C compiler ($CC) for the FPU state shim; this CPU has more XSAVE state than"
        note "UML 6.1 handles, so it will likely die at boot. Install one: apt-get install -y gcc libc6-dev"
    fi
fi

# ---------------------------------------------------------------- boot
KERNEL_ARGS=(
    "mem=$MEM"
    root=/dev/root rootfstype=hostfs rootflags=/ rw
    "init=$WORK/init.sh"
    con=null con0=fd:0,fd:1
    "umid=uml-vcan-$$" "uml_dir=$WORK/uml"
)
# Without --verbose only critical kernel messages (panics) reach the console.
[[ "$VERBOSE" == 1 ]] || KERNEL_ARGS+=(quiet loglevel=2)
mkdir -p "$WORK/uml"
T0=$(date +%s.%N)
# Own session and process group (setsid), so that a timeout can kill exactly what we started.
# Its stdin is /dev/null: UML must not take over (and reset) the caller's terminal.
TMPDIR="$UML_TMPDIR" TMP="$UML_TMPDIR" TEMP="$UML_TMPDIR" LD_PRELOAD="$PRELOAD" \
    setsid "$UML_KERNEL" "${KERNEL_ARGS[@]}" </dev/null &
UML_PID=$!

# Wait for UML to end or for the deadline, whichever comes first. The timer is a plain sleep
# with no hold on our stdout/stderr (a pipe reading our output must not wait for it).
sleep "$TIMEOUT" </dev/null >/dev/null 2>&1 &
SLEEP_PID=$!
finished=""
wait -n -p finished "$UML_PID" "$SLEEP_PID"
uml_rc=$?
if [[ "$finished" != "$UML_PID" ]]; then
    kill "$SLEEP_PID" 2>/dev/null; wait "$SLEEP_PID" 2>/dev/null
    note "error: timed out after $TIMEOUT s (--timeout): killing UML (process group $UML_PID)"
    kill_uml
    exit "$EXIT_INFRA"
fi
UML_PID=""
kill "$SLEEP_PID" 2>/dev/null; wait "$SLEEP_PID" 2>/dev/null
ELAPSED=$(awk -v a="$T0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')

if [[ ! -s "$STATUS" ]]; then
    die "UML ended (exit $uml_rc after $ELAPSED s) without the command's exit status: it did not boot or the guest failed (run with --verbose for kernel messages)"
fi
rc="$(cat "$STATUS")"
[[ "$rc" =~ ^[0-9]+$ ]] || die "unreadable exit status '$rc' in $STATUS"
note "UML ran $ELAPSED s in all; the command exited with status $rc"
exit "$rc"
