"""The controller's defaults against a user's node that publishes from Python: states and
setpoints at 100 or 400 Hz with a 30 ms gap every half second (as a node that now and then
calls a service), on a simulated clock. With the defaults (feedback older than 20 ms is stale,
15 stale cycles in a row fault) that must enable and stay ENABLED; a gap of 60 ms must fault.

test/test_controller_any_node.py runs the controller node against such a node over DDS; there the
gaps are a Python thread's sleeps on a shared machine, so it checks the wiring and the order of
the states, and this test the outcome, exactly.
"""

from __future__ import annotations

import pytest

from hexa_controller.config import ControllerConfig
from hexa_controller.supervisor import Controller, ControllerState, DriveStates, Setpoints

S = ControllerState
Q0 = (3.14, 0.0, 5.23, 2.09, 1.05, 4.19)
ZERO = (0.0,) * 6


def run(rate: float, gap: float, seconds: float = 3.0) -> list[tuple[float, str, str]]:
    """The controller at its rate (500 Hz) fed like the node feeds it: each cycle the newest
    state and setpoint, with their ages (now - receive time). The user's node publishes both at
    ``rate``, pausing ``gap`` s every half second; enable at 0.5 s. Every change of state, as
    (time, state, reason)."""
    cfg = ControllerConfig()
    ctrl = Controller(cfg)
    dt = 1.0 / cfg.rate_hz
    period = 1.0 / rate
    published, k, t_pub = -1.0, 0, 0.0  # the user's node: the last publish time, its count
    changes: list[tuple[float, str, str]] = []
    for n in range(int(round(seconds / dt))):
        now = n * dt
        while t_pub <= now:  # the user's node publishes (its gaps: every rate/2-th message)
            published = t_pub
            k += 1
            t_pub += period + (gap if k % int(rate / 2) == 0 else 0.0)
        if abs(now - 0.5) < dt / 2:
            assert ctrl.enable()[0]
        age = now - published
        out = ctrl.update(Setpoints(Q0, ZERO, None, age), DriveStates(Q0, ZERO, age), dt)
        if not changes or changes[-1][1] != out.state.name:
            changes.append((now, out.state.name, out.reason))
    return changes


@pytest.mark.parametrize("rate", [100.0, 400.0])
def test_a_user_node_with_30_ms_gaps_enables_and_stays_enabled(rate: float) -> None:
    changes = run(rate, 0.030)
    assert [s for _, s, _ in changes] == ["DISABLED", "ENABLED"], changes  # (fresh: at once)


@pytest.mark.parametrize("rate", [100.0, 400.0])
def test_a_60_ms_gap_is_stale_feedback_and_faults(rate: float) -> None:
    changes = run(rate, 0.060)
    states = [s for _, s, _ in changes]
    assert states == ["DISABLED", "ENABLED", "FAULT"], changes
    assert "stale" in changes[-1][2], changes[-1]
