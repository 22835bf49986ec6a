"""``Controller.update_values`` (the node's per-cycle entry point) equals ``Controller.update``."""

from __future__ import annotations

import math
import random

import pytest

from hexa_controller.config import ControllerConfig
from hexa_controller.supervisor import Controller, DriveStates, Setpoints


def _inputs(rng: random.Random, k: int) -> tuple[Setpoints | None, DriveStates | None]:
    q = [0.01 * math.sin(0.01 * k + i) for i in range(6)]
    sp = [v + rng.choice([0.0, 0.0005, -0.001, 0.3]) * (rng.random() < 0.3) for v in q]
    vel = [rng.uniform(-1, 1) for _ in range(6)]
    if rng.random() < 0.01:
        q[rng.randrange(6)] = math.nan
    stamp = 100.0 + 0.002 * k
    setpoints = None
    if rng.random() > 0.05:
        setpoints = Setpoints(
            sp,
            rng.choice([vel, None]),
            rng.choice([None, None, [0.1] * 6]),
            rng.choice([0.0, 0.001, 0.5]),
            rng.choice([stamp, stamp - 0.002, None]),
        )
    states = None
    if rng.random() > 0.05:
        states = DriveStates(q, vel, rng.choice([0.0, 0.002, 0.05]), rng.choice([stamp, None]))
    return setpoints, states


@pytest.mark.parametrize("seed", range(4))
def test_update_values_gives_what_update_gives(seed: int) -> None:
    rng = random.Random(seed)
    cfg = ControllerConfig(feedback_stale_cycles=3)
    a, b = Controller(cfg), Controller(cfg)
    for k in range(3000):
        if k % 200 == 0:  # enable, and out of faults now and then
            for c in (a, b):
                c.reset()
                c.enable()
        setpoints, states = _inputs(rng, k)
        ref = a.update(setpoints, states, 0.002)
        sp_args = (
            (None, None, None, 0.0, None)
            if setpoints is None
            else (
                setpoints.positions,
                setpoints.velocities,
                setpoints.accelerations,
                setpoints.age,
                setpoints.stamp,
            )
        )
        st_args = (
            (None, None, 0.0, None)
            if states is None
            else (states.positions, states.velocities, states.age, states.stamp)
        )
        got = b.update_values(*sp_args, *st_args, 0.002)
        assert repr(got) == repr(ref), k  # repr: NaN compares equal to NaN
        assert a.state == b.state and a.present == b.present and a.causes == b.causes
    assert {t.target for t in a.transitions} >= {a.state.ENABLED, a.state.FAULT}


def test_update_values_checks_its_inputs_as_update_does() -> None:
    c = Controller()
    with pytest.raises(ValueError, match="states.positions: need 6 values"):
        c.update_values(None, None, None, 0.0, None, [0.0] * 5, [0.0] * 6, 0.0, None, 0.002)
    with pytest.raises(ValueError, match="dt must be"):
        c.update_values(None, None, None, 0.0, None, None, None, 0.0, None, 0.0)
