"""run_at_rate: absolute deadlines, skipping ahead when late (ROS-free).

The loop's timing is checked on a simulated clock (exact, whatever the machine's load); one test
runs it on the real clock, for what no load can change: a deadline loop never runs early.
"""

from __future__ import annotations

import threading
import time

import pytest

from hexa_runtime.deadline import run_at_rate


class FakeClock:
    """``clock`` and ``sleep`` for run_at_rate: time moves only when slept, or as a test says;
    each sleep oversleeps by ``overshoot`` (a real sleep's wake-up latency)."""

    def __init__(self, t: float = 100.0, overshoot: float = 0.0) -> None:
        self.t, self.overshoot = t, overshoot
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        assert s > 0.0
        self.sleeps.append(s)
        self.t += s + self.overshoot


def test_runs_at_the_rate_from_absolute_deadlines() -> None:
    clock = FakeClock(overshoot=0.0003)  # every wake-up 0.3 ms late: no drift from it
    stop = threading.Event()
    starts: list[float] = []

    def cycle(now: float) -> None:
        starts.append(now)
        clock.t += 0.001  # the cycle's own work
        if len(starts) == 50:
            stop.set()

    run_at_rate(200.0, stop, cycle, clock=clock, sleep=clock.sleep)
    assert len(starts) == 50
    # cycle k starts at its deadline t0 + k/200 plus one wake-up latency, never more
    assert starts == pytest.approx([100.0 + 0.005 * (k + 1) + 0.0003 for k in range(50)])
    assert all(s == pytest.approx(0.005 - 0.0013) for s in clock.sleeps[1:])


def test_a_late_cycle_skips_the_missed_deadlines_and_reports_them() -> None:
    clock = FakeClock()
    stop = threading.Event()
    starts: list[float] = []
    skipped: list[int] = []

    def cycle(now: float) -> None:
        starts.append(now)
        if len(starts) == 3:
            clock.t += 0.0575  # a stall of 11.5 periods of 5 ms
        if len(starts) == 6:
            stop.set()

    run_at_rate(200.0, stop, cycle, skipped.append, clock=clock, sleep=clock.sleep)
    assert skipped == [10]  # the deadlines passed during the stall, less the one run at once
    gaps = [round(b - a, 9) for a, b in zip(starts, starts[1:], strict=False)]
    # no burst after the stall: the next cycle at once, then on the period again
    assert gaps == [0.005, 0.005, 0.0575, 0.0025, 0.005], gaps


def test_a_cycle_within_a_period_late_runs_at_once_and_catches_up() -> None:
    clock = FakeClock()
    stop = threading.Event()
    starts: list[float] = []
    skipped: list[int] = []

    def cycle(now: float) -> None:
        starts.append(now)
        if len(starts) == 2:
            clock.t += 0.008  # 1.6 periods: late, but less than a period past the next
        if len(starts) == 5:
            stop.set()

    run_at_rate(200.0, stop, cycle, skipped.append, clock=clock, sleep=clock.sleep)
    assert skipped == []
    assert [round(s - 100.0, 9) for s in starts] == [0.005, 0.01, 0.018, 0.02, 0.025]


def test_on_the_real_clock_a_cycle_never_starts_before_its_deadline() -> None:
    stop = threading.Event()
    starts: list[float] = []

    def cycle(now: float) -> None:
        starts.append(now)
        if len(starts) == 20:
            stop.set()

    t0 = time.monotonic()
    run_at_rate(200.0, stop, cycle)
    assert len(starts) == 20 and starts == sorted(starts)
    assert starts[-1] - t0 >= 20 * 0.005 - 1e-6  # (how late it can be is the machine's business)
