"""run_at_rate: absolute deadlines, skipping ahead when late (ROS-free)."""

from __future__ import annotations

import threading
import time

from hexa_runtime.deadline import run_at_rate


def test_runs_at_the_rate_from_absolute_deadlines() -> None:
    stop = threading.Event()
    starts: list[float] = []

    def cycle(now: float) -> None:
        starts.append(now)
        if len(starts) == 50:
            stop.set()

    t0 = time.monotonic()
    run_at_rate(200.0, stop, cycle)
    assert len(starts) == 50
    # 50 cycles of 5 ms from absolute deadlines: no drift from per-cycle sleep overhead
    assert 0.245 <= starts[-1] - t0 <= 0.245 + 0.1


def test_a_late_cycle_skips_the_missed_deadlines_and_reports_them() -> None:
    stop = threading.Event()
    starts: list[float] = []
    skipped: list[int] = []

    def cycle(now: float) -> None:
        starts.append(now)
        if len(starts) == 3:
            time.sleep(0.055)  # 11 periods of 5 ms
        if len(starts) == 6:
            stop.set()

    run_at_rate(200.0, stop, cycle, skipped.append)
    assert len(skipped) == 1 and 9 <= skipped[0] <= 11, skipped
    gaps = [b - a for a, b in zip(starts, starts[1:], strict=False)]
    assert all(g < 0.03 for g in gaps[3:]), gaps  # no burst, no second stall after the skip
