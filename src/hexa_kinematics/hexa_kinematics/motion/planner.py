"""The planner: segments sampled, solved and stretched until every limit holds."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import JOINT_NAMES, Geometry
from ..inverse import inverse, inverse_batch
from ..pose import Pose
from .limits import (
    _H,
    LIMIT_TOLERANCE,
    MAX_SAMPLES,
    MAX_STRETCH,
    FloatArray,
    MotionError,
    MotionLimits,
)
from .segments import (
    _Blend,
    _blend_duration,
    _evaluate,
    _kinematic_duration,
    _platform_excess,
    _pose_text,
    _Samples,
    _Segment,
)


@dataclass
class _Result:
    m: int
    samples: _Samples
    angles: FloatArray  # (m + 1, 6), row 0 = segment start
    velocities: FloatArray  # (m + 1, 6)
    blend: _Blend | None


class _Planner:
    def __init__(
        self,
        geometry: Geometry,
        limits: MotionLimits,
        dt: float,
        label: str,
    ) -> None:
        self.g = geometry
        self.lim = limits
        self.dt = dt
        self.label = label  # "goal" or "waypoint"

    def where(self, seg: _Segment) -> str:
        return "goal" if self.label == "goal" else f"waypoint {seg.waypoint}"

    def sample(
        self,
        p0: FloatArray,
        q0: FloatArray,
        a0: FloatArray,
        seg: _Segment,
        m: int,
        blend: _Blend | None,
        n0: int,
    ) -> _Result:
        """Sample a segment with ``m`` steps; raise MotionError on any infeasible sample."""
        dt = self.dt
        duration = m * dt
        tau = np.arange(m + 1, dtype=np.float64) * dt
        smp = _evaluate(p0, q0, seg, duration, tau, blend)
        angles, valid = inverse_batch(
            self.g, smp.positions, smp.quaternions, reference=a0, continuous=True
        )
        if not valid.all():
            k = int(np.flatnonzero(~valid)[0])
            ref = a0 if k == 0 else angles[k - 1]
            pos, quat = smp.positions[k], smp.quaternions[k]
            try:
                inverse(self.g, Pose(tuple(pos), tuple(quat)), reference=ref)  # type: ignore[arg-type]
                reason = "fails the feasibility check (at a constraint boundary)"
            except ValueError as exc:
                reason = str(exc)
            t = (n0 + k) * dt
            raise MotionError(
                f"motion to {self.where(seg)} rejected: sample at t = {t:.3f} s "
                f"({_pose_text(pos, quat)}): {reason}",
                waypoint=None if self.label == "goal" else seg.waypoint,
                time=t,
            )
        # Drive rates: central differences of the IK at tau +- h (true rates, also at the ends).
        plus = _evaluate(p0, q0, seg, duration, tau + _H, blend, derivatives=False)
        minus = _evaluate(p0, q0, seg, duration, tau - _H, blend, derivatives=False)
        qp, _ = inverse_batch(self.g, plus.positions, plus.quaternions, reference=angles)
        qm, _ = inverse_batch(self.g, minus.positions, minus.quaternions, reference=angles)
        vel = (qp - qm) / (2.0 * _H)
        bad = ~np.isfinite(vel)
        if bad.any():  # a neighbour just outside the workspace: one-sided difference
            one = np.where(np.isfinite(qp), (qp - angles) / _H, (angles - qm) / _H)
            vel = np.where(bad, one, vel)
            if not np.isfinite(vel).all():
                vel = np.where(np.isfinite(vel), vel, np.gradient(angles, dt, axis=0))
        vel[-1] = 0.0  # every segment ends at rest (s' = 0 and the blend is over)
        return _Result(m, smp, angles, vel, blend)

    def drive_excess(self, res: _Result) -> tuple[float, str, float, float, str]:
        """(ratio, drive, value, limit, 'velocity'|'acceleration') of the worst drive."""
        vel = res.velocities
        acc = np.diff(vel, axis=0) / self.dt if vel.shape[0] > 1 else np.zeros((1, 6))
        vmax = np.max(np.abs(vel), axis=0)
        amax = np.max(np.abs(acc), axis=0)
        rv = vmax / self.lim.drive_velocity
        ra = np.sqrt(amax / self.lim.drive_acceleration)
        iv, ia = int(np.argmax(rv)), int(np.argmax(ra))
        if rv[iv] >= ra[ia]:
            return (
                float(rv[iv]),
                JOINT_NAMES[iv],
                float(vmax[iv]),
                self.lim.drive_velocity,
                "velocity",
            )
        return (
            float(ra[ia]),
            JOINT_NAMES[ia],
            float(amax[ia]),
            self.lim.drive_acceleration,
            "acceleration",
        )

    def plan_segment(
        self,
        p0: FloatArray,
        q0: FloatArray,
        a0: FloatArray,
        seg: _Segment,
        n0: int,
        blend0: tuple[FloatArray, FloatArray] | None,
    ) -> _Result:
        """Fastest feasible sampling of a segment, then the requested arrival time if any."""
        dt, lim = self.dt, self.lim
        t_kin, binding = _kinematic_duration(seg, lim)
        blend: _Blend | None = None
        if blend0 is not None:
            tb = _blend_duration(blend0[0], blend0[1], lim)
            blend = _Blend(blend0[0], blend0[1], tb)
            if tb > t_kin:
                t_kin, binding = tb, "blend of the start twist"
        m_kin = max(1, math.ceil(t_kin / dt - 1e-9)) if t_kin > 0.0 else 0
        if n0 + m_kin > MAX_SAMPLES:
            raise MotionError(
                f"motion to {self.where(seg)} would need more than {MAX_SAMPLES} samples "
                f"({t_kin:.1f} s at dt = {dt} s)"
            )
        m = m_kin
        while True:  # stretch until the platform (blend) and drive limits hold
            if blend is not None:
                blend.tb = min(blend.tb, m * dt)
            res = self.sample(p0, q0, a0, seg, m, blend, n0)
            pr, pkey, pval, plim = _platform_excess(res.samples, lim)
            dr, dname, dval, dlim, dkind = self.drive_excess(res)
            ratio = max(pr, dr)
            if ratio <= 1.0 + LIMIT_TOLERANCE:
                break
            if dr >= pr:
                binding = f"drive_{dkind}"
                what = f"{dname} {dkind} {dval:.4g} rad/s{'^2' if dkind != 'velocity' else ''}"
                what += f" exceeds {dlim:.4g}"
                key = dname
            else:
                binding = pkey
                what = f"platform {pkey.replace('_', ' ')} {pval:.4g} exceeds {plim:.4g}"
                key = pkey
            factor = max(ratio * (1.0 + 1e-3), (m + 1) / max(m, 1))
            m_new = math.ceil(m * factor)
            if m_new > MAX_STRETCH * max(m_kin, 1) or n0 + m_new > MAX_SAMPLES:
                raise MotionError(
                    f"motion to {self.where(seg)} rejected: {what} even after stretching time "
                    f"{m / max(m_kin, 1):.2g}x (limit {MAX_STRETCH:g}x)",
                    key=key,
                    waypoint=None if self.label == "goal" else seg.waypoint,
                )
            if blend is not None:
                blend.tb *= m_new / m
            m = m_new
        if seg.arrival is None:
            return res
        earliest = (n0 + m) * dt
        if seg.arrival < earliest - 1e-9 * max(1.0, earliest):
            raise MotionError(
                f"waypoint {seg.waypoint}: arrival time {seg.arrival:.3f} s is too early for the "
                f"limits ({binding} binds); the earliest feasible arrival is {earliest:.3f} s",
                key=binding,
                waypoint=seg.waypoint,
                time=earliest,
            )
        m_req = max(m, round(seg.arrival / dt) - n0)
        if m_req == m:
            return res
        if n0 + m_req > MAX_SAMPLES:
            raise MotionError(
                f"waypoint {seg.waypoint}: arrival time {seg.arrival:.3f} s would need more than "
                f"{MAX_SAMPLES} samples at dt = {dt} s",
                waypoint=seg.waypoint,
            )
        res = self.sample(p0, q0, a0, seg, m_req, blend, n0)
        pr, pkey, _, _ = _platform_excess(res.samples, lim)
        dr, dname, _, _, dkind = self.drive_excess(res)
        if max(pr, dr) > 1.0 + LIMIT_TOLERANCE:  # not expected: slower is never harder
            raise MotionError(
                f"waypoint {seg.waypoint}: arrival time {seg.arrival:.3f} s breaks "
                f"{pkey if pr > dr else f'{dname} {dkind}'} limit",
                waypoint=seg.waypoint,
            )
        return res
