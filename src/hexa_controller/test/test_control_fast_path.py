"""AxisLoop.update with conditionals gives exactly what the min/max formulation gave.

The reference below is the loop as first written (``max(-lim, min(lim, u))`` and so on); the
two are run side by side on random inputs, NaN and inf included, and must agree bit for bit.
"""

from __future__ import annotations

import math
import random

import pytest

from hexa_controller.config import AxisGains
from hexa_controller.control import AxisLoop


class ReferenceLoop:
    def __init__(self, gains: AxisGains, derivative_source: str) -> None:
        self.gains, self.derivative_source = gains, derivative_source
        self.integral = self.rate = self.effort = 0.0
        self.limited = False
        self._q_prev: float | None = None

    def reset(self, position: float | None = None, rate: float = 0.0, effort: float = 0.0) -> None:
        self.integral = 0.0
        self.rate = rate if math.isfinite(rate) else 0.0
        self.effort = effort
        self.limited = False
        self._q_prev = position

    def update(self, sp_q: float, sp_v: float, sp_a: float, q: float, v: float, dt: float) -> float:
        g = self.gains
        e = sp_q - q
        if self.derivative_source == "velocity":
            r = v
        else:
            r = 0.0 if self._q_prev is None else (q - self._q_prev) / dt
        self._q_prev = q
        if g.derivative_tau > 0.0:
            self.rate += (1.0 - math.exp(-dt / g.derivative_tau)) * (r - self.rate)
        else:
            self.rate = r
        ff = g.kv * sp_v + g.ka * sp_a
        if g.friction_ff > 0.0:
            ff += g.friction_ff * max(-1.0, min(1.0, sp_v / g.friction_ff_band))
        base = g.kp * e - g.kd * self.rate + ff
        il = g.integrator_limit
        step = g.ki * e * dt
        integral = max(-il, min(il, self.integral + step))
        u = base + integral
        lim = g.effort_limit
        out = max(-lim, min(lim, u))
        ds = g.slew_limit * dt
        out = max(self.effort - ds, min(self.effort + ds, out))
        self.limited = out != u
        if self.limited and (u - out) * step > 0.0:
            integral = max(-il, min(il, self.integral))
            u = base + integral
            out = max(self.effort - ds, min(self.effort + ds, max(-lim, min(lim, u))))
        self.integral = integral
        self.effort = out
        return out


def _same(a: float | None, b: float | None) -> bool:
    if a is None or b is None:
        return a is b
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b) and type(a) is type(b)


@pytest.mark.parametrize("seed", range(6))
def test_the_fast_update_equals_the_reference(seed: int) -> None:
    rng = random.Random(seed)

    def value() -> float:
        r = rng.random()
        if r < 0.02:
            return math.nan
        if r < 0.04:
            return rng.choice([math.inf, -math.inf])
        if r < 0.1:
            return rng.choice([0.0, -0.0])
        return rng.uniform(-2.0, 2.0) * rng.choice([1, 10, 100])

    for _ in range(40):
        limit = rng.choice([9.0, 1.0, 12.0, 5])
        gains = AxisGains(
            kp=rng.uniform(0, 300), ki=rng.uniform(0, 500), kd=rng.uniform(0, 10),
            kv=rng.uniform(0, 5), ka=rng.uniform(0, 0.1), friction_ff=rng.choice([0.0, 0.05, 0.5]),
            friction_ff_band=rng.uniform(0.001, 1), derivative_tau=rng.choice([0.0, 0.0005, 0.01]),
            effort_limit=limit, slew_limit=rng.choice([3000.0, 10.0, 1e5]),
            integrator_limit=rng.choice([0.0, 0.5, 1.0]),
        )  # fmt: skip
        source = rng.choice(["velocity", "position"])
        fast, ref = AxisLoop(gains, source), ReferenceLoop(gains, source)
        for _ in range(200):
            if rng.random() < 0.01:
                args = (value(), value(), value())
                fast.reset(*args)
                ref.reset(*args)
            x = (value(), value(), value(), value(), value(), rng.choice([0.002, 0.0031, 1e-6]))
            assert _same(fast.update(*x), ref.update(*x)), x
            for name in ("integral", "rate", "effort", "_q_prev"):
                assert _same(getattr(fast, name), getattr(ref, name)), (name, x)
            assert fast.limited == ref.limited
