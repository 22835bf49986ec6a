"""The compiled ENABLED cycle (_fastctl) against its reference (Controller.update_values).

Two controllers see the same inputs, one with the C cycle and one without (``_fast = None``:
the Python reference runs every cycle). After every cycle the outputs and the whole internal
state (supervisor and the six loops) must be the same, bit for bit (compared by repr, so NaN
and -0.0 count), and the C cycle must have taken most of the cycles, so a version that always
declines fails too.
"""

from __future__ import annotations

import math
import random
from typing import Any

import pytest

from hexa_controller.config import ControllerConfig
from hexa_controller.supervisor import Controller

fast = pytest.importorskip("hexa_controller._fastctl", reason="the extension is not built")

DT = 0.002


def _snapshot(c: Controller) -> str:
    loops = [(lp.integral, lp.rate, lp.effort, lp.limited, lp._q_prev) for lp in c.loops]
    return repr(
        (
            c.state,
            c.reason,
            c.causes,
            c.present,
            c.time,
            c.cycles,
            c._stale,
            c._hold,
            c._sp_prev,
            c._sp_acc,
            c._last_q,
            loops,
            list(c.transitions),
        )
    )


def _pair(cfg: ControllerConfig) -> tuple[Controller, Controller]:
    ref, got = Controller(cfg), Controller(cfg)
    ref._fast = None
    assert got._fast is not None
    return ref, got


class Gen(list):  # type: ignore[type-arg]
    """An input given as an iterator (each controller gets a fresh one)."""


def _fresh(args: tuple[Any, ...]) -> tuple[Any, ...]:
    return tuple(iter(a) if isinstance(a, Gen) else a for a in args)


def _run(ref: Controller, got: Controller, args: tuple[Any, ...]) -> None:
    try:
        want = repr(ref.update_values(*_fresh(args)))
    except ValueError as exc:
        with pytest.raises(ValueError, match=str(exc)[:20]):
            got.update_values(*_fresh(args))
        return
    assert repr(got.update_values(*_fresh(args))) == want
    assert _snapshot(got) == _snapshot(ref)


def _scenario(rng: random.Random, k: int, t: float) -> tuple[Any, ...]:
    """One cycle's inputs: a drive following a sine closely, with every kind of upset now and
    then (NaN, stale or missing feedback, old or missing setpoints, jumps, big errors, missing
    or repeated stamps, stamps that go back or leap, ints, tuples, iterators, a wrong length,
    another dt)."""
    sp = [0.3 * math.sin(1.3 * t + i) for i in range(6)]
    spv = [0.39 * math.cos(1.3 * t + i) for i in range(6)]
    q = [a - rng.gauss(0.0, 2e-4) for a in sp]
    qd = [v + rng.gauss(0.0, 0.01) for v in spv]
    sp_acc: Any = None
    sp_age, age = rng.choice([0.0, 0.0005, 0.001]), rng.choice([0.0, 0.0004, 0.002])
    sp_stamp: Any = 100.0 + t
    stamp: Any = 100.0 + t - rng.choice([0.0, 0.001, 0.003])
    dt = DT if rng.random() < 0.9 else rng.choice([0.0019, 0.0031, 0.0005, 0.02])
    u = rng.random()
    if u < 0.01:
        q[rng.randrange(6)] = rng.choice([math.nan, math.inf])
    elif u < 0.02:
        age = 0.5  # stale
    elif u < 0.03:
        sp_age = 1.0  # old setpoint: hold
    elif u < 0.035:
        sp[rng.randrange(6)] += 0.3  # jump
    elif u < 0.04:
        q[rng.randrange(6)] += 0.25  # following error
    elif u < 0.05:
        sp_stamp = None
    elif u < 0.06:
        stamp = None
    elif u < 0.07:
        sp_acc = [rng.uniform(-2, 2) for _ in range(6)]
    elif u < 0.08:
        spv = None
    elif u < 0.09:
        q = tuple(q)
        sp = [int(round(a)) for a in sp]  # ints are numbers too
    elif u < 0.095:
        q = q[:5]  # both raise
    elif u < 0.10:
        q = qd = None
    elif u < 0.11:
        sp_age = math.nan
    elif u < 0.12:
        sp_stamp -= rng.choice([0.004, 0.2])  # back in time
    elif u < 0.13:
        sp_stamp += 0.2  # a leap longer than setpoint_max_age
    elif u < 0.135:
        sp_stamp = round(sp_stamp)  # an int stamp
    elif u < 0.14:
        stamp = round(stamp)
    elif u < 0.15:
        q, sp = Gen(q), Gen(sp)  # iterators
    # the setpoints' efforts (torque feedforward): mostly there, sometimes not, or broken
    spe: Any = [0.8 * math.sin(1.3 * t + i) + rng.gauss(0.0, 0.01) for i in range(6)]
    w = rng.random()
    if w < 0.1:
        spe = None
    elif w < 0.11:
        spe[rng.randrange(6)] = math.nan
    elif w < 0.115:
        spe = spe[:5]
    elif w < 0.12:
        spe = tuple(spe)
    return (sp, spv, sp_acc, sp_age, sp_stamp, q, qd, age, stamp, dt, spe)


CONFIGS = {
    "default": ControllerConfig(),
    "latency": ControllerConfig(latency_compensation=True),
    "position_rate": ControllerConfig(derivative_source="position", derivative_tau=(0.0,) * 6),
    "no_estimate": ControllerConfig(
        setpoint_acceleration_from_velocity=False, align_setpoint=False, feedback_stale_cycles=2
    ),
    "tight_slew": ControllerConfig(slew_limit=(40.0,) * 6, effort_limit=(2.0,) * 6),
    "no_effort_ff": ControllerConfig(effort_feedforward=False),
}


@pytest.mark.parametrize("name", sorted(CONFIGS))
@pytest.mark.parametrize("seed", range(2))
def test_c_cycle_equals_the_reference(name: str, seed: int) -> None:
    rng = random.Random(seed)
    ref, got = _pair(CONFIGS[name])
    t = 0.0
    repeat: tuple[Any, ...] | None = None
    for k in range(2500):
        if ref.state.value in ("DISABLED", "FAULT") and rng.random() < 0.2:
            for c in (ref, got):  # out of the fault, and enabled again
                c.reset()
                c.enable()
        t += DT
        args = _scenario(rng, k, t)
        if repeat is not None and rng.random() < 0.05:
            args = repeat  # the same setpoint again (equal stamps: the held acceleration)
        repeat = args
        _run(ref, got, args)
    taken, declined = got._fast.counts()  # type: ignore[attr-defined]
    assert taken > 0.6 * (taken + declined), (taken, declined)
    assert declined > 0
    assert {tr.target for tr in ref.transitions} >= {ref.state.ENABLED, ref.state.FAULT}


def test_c_cycle_declines_a_loop_whose_gains_were_replaced() -> None:
    ref, got = _pair(ControllerConfig())
    for c in (ref, got):
        c.enable()
    args = ([0.0] * 6, [0.0] * 6, None, 0.0, 1.0, [0.0] * 6, [0.0] * 6, 0.0, 1.0, DT)
    _run(ref, got, args)
    from hexa_controller.config import AxisGains

    for c in (ref, got):
        c.loops[2].gains = AxisGains(kp=50.0)
    before = got._fast.counts()  # type: ignore[attr-defined]
    args = ([0.01] * 6, [0.0] * 6, None, 0.0, 1.002, [0.0] * 6, [0.0] * 6, 0.0, 1.002, DT)
    _run(ref, got, args)
    assert got._fast.counts()[1] == before[1] + 1  # type: ignore[attr-defined]


def test_pure_python_when_asked(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HEXA_CONTROLLER_PURE", "1")
    assert Controller()._fast is None
    monkeypatch.setenv("HEXA_CONTROLLER_PURE", "0")
    assert Controller()._fast is not None


def test_a_config_with_int_gains_runs_the_reference() -> None:
    # (ints stay ints through the Python loop, e.g. an effort at the limit; C would give floats)
    assert Controller(ControllerConfig(effort_limit=(9,) * 6))._fast is None
