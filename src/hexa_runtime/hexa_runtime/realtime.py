"""Scheduling of the suite's deadline threads (Linux): real-time priority where permitted.

Used by the controller's cycle thread, the hil_bridge's cycle thread
(hexa_hil_bridge.bridge_runner), the all-in-one host cycle (hexa_runtime.host_cycle) and the
simulated target's thread (hexa_hil_bridge.target_sim). Each sleeps to absolute deadlines.
Two things make it wake late that no Python code can fix: the kernel's scheduler (another
process on the core runs first) and, for normal threads, the 50 µs timer slack the kernel may
add to every sleep. A SCHED_FIFO thread preempts every normal thread on wake-up and sleeps
without slack. (The third, waiting for the GIL, is the caller's business: see controller_node
and host_cycle.)

:func:`make_current_thread_realtime` asks for SCHED_FIFO for the calling thread. Where that is
not permitted (no CAP_SYS_NICE and RLIMIT_RTPRIO 0, or not Linux) it falls back silently to the
normal scheduler with a timer slack of 1 ns, and says so in the returned note (the node puts it
on /diagnostics). ``HEXA_CONTROLLER_REALTIME=0`` in the environment turns every such request off.

Only the deadline threads ask for it; what else was tried is in docs/performance.md.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

__all__ = ["ENV_SWITCH", "check_priority", "make_current_thread_realtime", "realtime_requested"]

ENV_SWITCH = "HEXA_CONTROLLER_REALTIME"  #: "0" turns SCHED_FIFO off
_PR_SET_TIMERSLACK = 29  # linux/prctl.h


def realtime_requested() -> bool:
    return os.environ.get(ENV_SWITCH, "1").strip().lower() not in ("0", "false", "no", "off")


def check_priority(value: object, name: str = "priority") -> int:
    """``value`` if it is a valid SCHED_FIFO priority request (an integer in 0..99, 0: normal
    scheduling); raises ValueError saying what is allowed otherwise."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 99:
        raise ValueError(
            f"{name} must be an integer in 0..99 (0: normal scheduling), got {value!r}"
        )
    return value


def _set_timer_slack(ns: int) -> bool:
    """prctl(PR_SET_TIMERSLACK) for the calling thread (unprivileged); False if unavailable."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        return int(libc.prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(ns), 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def make_current_thread_realtime(priority: int) -> str:
    """SCHED_FIFO at ``priority`` (1-99) for the calling thread, if permitted; returns a note.

    ``priority`` 0 or ``HEXA_CONTROLLER_REALTIME=0``: only the timer slack is cut. Never raises.
    """
    if priority > 0 and realtime_requested() and hasattr(os, "sched_setscheduler"):
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            return f"SCHED_FIFO {priority}"
        except OSError as exc:  # EPERM without CAP_SYS_NICE / RLIMIT_RTPRIO; EINVAL
            why = f"SCHED_FIFO {priority} not permitted ({exc.strerror or exc})"
    elif priority > 0 and realtime_requested():
        why = "SCHED_FIFO not available on this platform"
    else:
        why = f"SCHED_FIFO off ({ENV_SWITCH}=0)" if priority > 0 else "SCHED_FIFO off"
    slack = "timer slack 1 ns" if _set_timer_slack(1) else "default timer slack"
    return f"normal scheduling: {why}; {slack}"
