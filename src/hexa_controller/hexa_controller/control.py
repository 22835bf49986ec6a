"""Per-drive position loop of the hexa controller (ROS-free, no clock reads).

Control law (one drive; units rad, rad/s, rad/s², N·m; ``e = q_sp - q``)::

    u = kp·e + I + D + kv·v_sp + ka·a_sp + τ_sp + friction_ff·sat(v_sp / friction_ff_band)
    I += ki·e·dt                       (clamped to ±integrator_limit, conditional, see below)
    D = -kd·r_f,  r_f += α (r - r_f),  α = 1 - exp(-dt / derivative_tau)
    effort = slew(clamp(u, ±effort_limit), ±slew_limit·dt around the previous effort)

* Derivative on the measurement, never on the error, so a setpoint step gives no derivative
  kick. ``r`` is the measured rate: the drive's own velocity estimate (``derivative_source:
  velocity``, the default: sampled on the target, so host-side jitter does not enter it), or the
  backward difference of the measured position over ``dt`` (``position``). ``r_f`` is ``r``
  through a first-order low-pass with time constant ``derivative_tau`` (0: no filter).
* Velocity feedforward ``kv`` must be ``kd + b`` (b: viscous friction) for zero following error
  on a ramp: the damping term acts on the measured rate only, so the feedforward supplies it.
  Acceleration feedforward ``ka`` is the drive inertia J less ``kd`` times the lag of the
  measured rate (the damping term already pushes by that much while accelerating). The Coulomb
  term is ``friction_ff`` times ``v_sp / band`` clamped to ±1 (a smooth sign of the setpoint's
  velocity, so it does not chatter at rest).
* Anti-windup by clamping (conditional integration): the integral term is kept within
  ``±integrator_limit`` and, in a cycle where the output is limited (by the saturation or the
  slew limit), the integral is not advanced if that would push further into the limit. It never
  has to unwind after a saturated move, which is why it was chosen over back-calculation (no
  extra tracking gain to tune).
* Output saturation ``±effort_limit`` (default 9 N·m: the simulated drive saturates at 10, the
  target rejects commands beyond 12) and slew limit ``slew_limit`` (N·m/s).

Default gains: pole placement of the delay-free loop at a triple real pole ω = 35 rad/s on
target_sim's drive (J = 0.0448 kg·m², b = 0.05 N·m·s/rad), ki cut to a tenth, kv = kd + b,
ka = J − kd·1.5 ms, Coulomb feedforward = the plant's 0.06 N·m. Derivation, margins with the
3 ms loop delay and the lockstep checks: docs/control.md.
"""

from __future__ import annotations

import math

from .config import AxisGains

__all__ = ["AxisLoop"]


class AxisLoop:
    """One drive's loop; :meth:`update` once per cycle, :meth:`reset` when (re)enabling."""

    __slots__ = ("gains", "derivative_source", "integral", "rate", "effort", "limited", "_q_prev")

    def __init__(self, gains: AxisGains | None = None, derivative_source: str = "velocity") -> None:
        if derivative_source not in ("velocity", "position"):
            raise ValueError(
                f"derivative_source must be 'velocity' or 'position', got {derivative_source!r}"
            )
        self.gains = gains if gains is not None else AxisGains()
        self.derivative_source = derivative_source
        self.integral = 0.0  #: the integral term ki·∫e [N·m]
        self.rate = 0.0  #: filtered measured rate r_f [rad/s]
        self.effort = 0.0  #: last output [N·m]
        self.limited = False  #: the last output was limited (saturation or slew)
        self._q_prev: float | None = None

    def reset(self, position: float | None = None, rate: float = 0.0, effort: float = 0.0) -> None:
        """Clear the integrator; start the derivative filter at ``rate``, the slew at ``effort``."""
        self.integral = 0.0
        self.rate = rate if math.isfinite(rate) else 0.0
        self.effort = effort
        self.limited = False
        self._q_prev = position

    def update(
        self,
        sp_position: float,
        sp_velocity: float,
        sp_acceleration: float,
        position: float,
        velocity: float,
        dt: float,
        sp_effort: float = 0.0,
    ) -> float:
        """One cycle: setpoint and measurement in, effort [N·m] out (``dt`` in s, > 0).
        ``sp_effort``: the torque the motion needs (N·m, the inverse dynamics), fed forward."""
        # Written out with conditionals instead of min/max calls (the same values, NaN
        # included: min(a, b) is b if b < a else a): this runs six times per cycle.
        g = self.gains
        e = sp_position - position
        # Derivative on the measurement, first-order filtered.
        if self.derivative_source == "velocity":
            r = velocity
        else:
            r = 0.0 if self._q_prev is None else (position - self._q_prev) / dt
        self._q_prev = position
        tau = g.derivative_tau
        rate = self.rate
        if tau > 0.0:
            rate += (1.0 - math.exp(-dt / tau)) * (r - rate)
        else:
            rate = r
        self.rate = rate
        ff = g.kv * sp_velocity + g.ka * sp_acceleration + sp_effort
        fr = g.friction_ff
        if fr > 0.0:
            x = sp_velocity / g.friction_ff_band
            x = x if x < 1.0 else 1.0
            ff += fr * (x if x > -1.0 else -1.0)
        base = g.kp * e - g.kd * rate + ff
        il = g.integrator_limit
        step = g.ki * e * dt
        i = self.integral + step
        i = i if i < il else il
        integral = i if i > -il else -il
        u = base + integral
        lim = g.effort_limit
        prev = self.effort
        ds = g.slew_limit * dt
        hi, lo = prev + ds, prev - ds
        out = u if u < lim else lim
        out = out if out > -lim else -lim
        out = out if out < hi else hi
        out = out if out > lo else lo
        self.limited = out != u
        if self.limited and (u - out) * step > 0.0:
            # Clamping anti-windup: do not integrate further into the limit.
            i = self.integral
            i = i if i < il else il
            integral = i if i > -il else -il
            u = base + integral
            out = u if u < lim else lim
            out = out if out > -lim else -lim
            out = out if out < hi else hi
            out = out if out > lo else lo
        self.integral = integral
        self.effort = out
        return out
