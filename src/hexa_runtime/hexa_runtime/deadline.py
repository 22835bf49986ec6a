"""``run_at_rate``: a loop that sleeps to absolute deadlines (ROS-free).

The nodes' fixed-rate loops (the controller's cycle, ik_service's setpoint stream, the bridge's
cycle) and the all-in-one host cycle use it instead of rclpy timers, which drop ticks when late
(docs/architecture.md §3). A cycle that starts more than one period late skips the missed deadlines
instead of running a burst, and reports how many it skipped.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

__all__ = ["run_at_rate"]


def run_at_rate(
    rate_hz: float,
    stop: threading.Event,
    cycle: Callable[[float], object],
    on_late: Callable[[int], None] | None = None,
    *,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], object] = time.sleep,
) -> None:
    """Call ``cycle(now)`` (``now`` = ``time.monotonic()`` at the start) every ``1/rate_hz`` s
    from absolute deadlines until ``stop`` is set. When a cycle would start more than one period
    late, the missed deadlines are skipped and ``on_late(missed)`` is called first. ``clock``
    and ``sleep``: the time source (a simulated one in tests)."""
    dt = 1.0 / rate_hz
    deadline = clock()
    while not stop.is_set():
        deadline += dt
        delay = deadline - clock()
        if delay > 0:
            sleep(delay)
        elif delay < -dt:
            missed = int(-delay / dt)
            deadline += missed * dt
            if on_late is not None:
                on_late(missed)
        cycle(clock())
