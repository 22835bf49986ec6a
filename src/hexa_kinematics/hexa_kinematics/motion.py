"""Motion generation: time-parameterised, fully checked drive trajectories (ROS-free).

A motion goes from the current setpoint to a goal pose (:func:`plan_motion`) or through a list of
waypoints (:func:`plan_path`, for ``nav_msgs/Path`` goals).

Geometric path
    Each segment is a straight line in position and a rotation about one fixed axis of
    ``hexa_base`` in orientation: ``p(s) = p0 + s dp`` and ``Rot(s) = Exp(s theta n) Rot0`` for
    ``s`` in [0, 1]. Between two poses ``theta n`` is the *shortest* rotation (a slerp, at most
    180 degrees), so a yaw turn beyond 180 degrees needs several goals or a path; in a path, runs of
    waypoints that lie on one straight line and turn about one axis at a proportional rate (e.g. a
    720 degree yaw in 90 degree steps) are merged into one segment whose rotation angle may exceed
    180 degrees. Choose steps below 180 degrees: at exactly 180 the direction is not defined.

Time law
    Every segment uses the minimum-jerk (quintic) profile ``s(u) = 10u^3 - 15u^4 + 6u^5`` with
    ``u = t / T``: zero velocity and acceleration at both ends, peaks ``|s'| = 15/8``,
    ``|s''| = 10/sqrt(3)``, ``|s'''| = 60`` (per ``T``, ``T^2``, ``T^3``). ``T`` is the smallest
    duration meeting the linear and angular velocity, acceleration and jerk limits, rounded up to
    the sample grid. Segments start and end at rest: velocity is continuous at every waypoint
    (zero at a corner, where straight segments cannot be joined with a non-zero velocity; through
    the merged collinear runs above the velocity does not drop).

Checks
    Every sample of the whole motion is solved with :func:`inverse_batch` (``continuous=True``,
    from ``start_angles``); an infeasible sample raises :class:`MotionError` naming the time, the
    pose and the violated constraint, before anything is returned. Drive velocities are the central
    differences of the inverse kinematics at ``t +- 10 us`` (so they are the true rates, also at the
    ends); drive accelerations are their differences per sample. If a drive limit binds, the
    segment's duration is stretched and the segment re-sampled, up to :data:`MAX_STRETCH` times the
    kinematic minimum; beyond that, :class:`MotionError`.

Preemption
    With ``start_twist = (v0, w0)`` (the current setpoint's twist, e.g. from
    :meth:`Trajectory.state_at`) a blend term is added over the first ``Tb`` seconds:
    ``p += v0 c(t)`` and ``Rot = Exp(w0 c(t)) Rot_nominal`` with ``c(t) = Tb b(t / Tb)``,
    ``b(u) = u (1 - u)^3 (1 + 3u)``: ``b(0) = 0, b'(0) = 1, b''(0) = 0`` and ``b, b', b''`` vanish
    at ``u = 1``, so the new motion starts with exactly the current position and velocity (and zero
    acceleration) and the blend is gone, with zero velocity and acceleration, after ``Tb``, well
    before the goal (``Tb <= T`` of the first segment). ``Tb`` is the smallest meeting the
    acceleration and jerk limits; the summed profile is checked sample by sample against every
    platform limit (exact derivative formulas) and ``T``, ``Tb`` stretched together if needed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import numpy.typing as npt

from .errors import KinematicsError
from .geometry import JOINT_NAMES, Geometry
from .inverse import inverse, inverse_batch
from .pose import Pose, matrix_from_quaternion, rpy_from_matrix

FloatArray = npt.NDArray[np.float64]

#: A segment's duration is stretched at most this many times its kinematic minimum for the drive
#: limits; beyond it the motion is rejected.
MAX_STRETCH = 8.0
#: Motions needing more samples than this are rejected (protects the node from absurd goals).
MAX_SAMPLES = 2_000_000
#: Relative tolerance of the limit checks inside the planner (round-off only).
LIMIT_TOLERANCE = 1e-9
#: Time step (s) of the central differences that give the drive velocities.
_H = 1e-5
#: Below this a segment has no length (m) or no rotation (rad).
_ZERO = 1e-12

# Peaks of the quintic s(u) derivatives on [0, 1].
_S1_MAX = 15.0 / 8.0
_S2_MAX = 10.0 / math.sqrt(3.0)
_S3_MAX = 60.0


class MotionError(KinematicsError):
    """A motion is rejected: its message says what was wrong and where.

    ``key`` names the limit or argument concerned (e.g. ``"linear_velocity"``, ``"drive_b2"``)
    when there is one; ``waypoint`` is the 1-based waypoint index (``None`` for a single goal);
    ``time`` the time (s, from the motion start) of the offending sample, if any.
    """

    def __init__(
        self,
        message: str,
        *,
        key: str | None = None,
        waypoint: int | None = None,
        time: float | None = None,
    ) -> None:
        self.key = key
        self.waypoint = waypoint
        self.time = time
        super().__init__(message)


# --------------------------------------------------------------------------------------- limits
@dataclass(frozen=True)
class MotionLimits:
    """Limits of a motion, SI units. Every value must be finite and > 0."""

    linear_velocity: float = 0.05
    """Largest platform speed ``|v|`` (m/s)."""
    linear_acceleration: float = 0.5
    """Largest platform acceleration ``|dv/dt|`` (m/s^2)."""
    linear_jerk: float = 10.0
    """Largest platform jerk ``|d^2v/dt^2|`` (m/s^3)."""
    angular_velocity: float = 0.5
    """Largest platform angular speed ``|omega|`` (rad/s, base frame)."""
    angular_acceleration: float = 5.0
    """Largest ``|d omega/dt|`` (rad/s^2, base frame)."""
    angular_jerk: float = 100.0
    """Largest ``|d^2 omega/dt^2|`` (rad/s^3, base frame)."""
    drive_velocity: float = 3.0
    """Largest rate of each drive angle (rad/s, per drive)."""
    drive_acceleration: float = 40.0
    """Largest acceleration of each drive angle (rad/s^2, per drive)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _positive_limit(f.name, getattr(self, f.name)))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> MotionLimits:
        """Build from a mapping of some of the field names (the rest keep their defaults).

        An unknown key, a non-number, a non-finite or a non-positive value raises
        :class:`MotionError` naming the key and the rule.
        """
        if not isinstance(data, Mapping):
            raise MotionError(f"motion limits must be a mapping of keys, got {type(data).__name__}")
        names = [f.name for f in fields(cls)]
        for key in data:
            if key not in names:
                raise MotionError(
                    f"motion limit '{key}': unknown key; allowed keys are {', '.join(names)}",
                    key=str(key),
                )
        return cls(**{k: _positive_limit(k, v) for k, v in data.items()})

    def scaled(self, factor: float) -> MotionLimits:
        """The limits of the same motions run ``1 / factor`` times slower (``factor`` in
        (0, 1]): velocities times ``factor``, accelerations times its square, jerks times its
        cube, so a rest-to-rest motion planned with them takes ``1 / factor`` times as long."""
        k = float(factor)
        if not 0.0 < k <= 1.0:
            raise MotionError(f"scaling factor must be in (0, 1], got {factor!r}", key="scaling")
        power = {"velocity": 1, "acceleration": 2, "jerk": 3}
        return MotionLimits(
            **{
                f.name: getattr(self, f.name) * k ** power[f.name.rsplit("_", 1)[1]]
                for f in fields(self)
            }
        )

    def to_mapping(self) -> dict[str, float]:
        """The limits as a plain dict (e.g. for YAML or run metadata)."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


def _positive_limit(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise MotionError(f"motion limit '{key}': must be a number, got {value!r}", key=key)
    v = float(value)
    if not math.isfinite(v):
        raise MotionError(f"motion limit '{key}': must be finite, got {v!r}", key=key)
    if v <= 0.0:
        raise MotionError(f"motion limit '{key}': must be > 0, got {v!r}", key=key)
    return v


# ----------------------------------------------------------------------------------- trajectory
@dataclass(frozen=True)
class Trajectory:
    """A sampled, fully checked motion (arrays are read-only).

    ``dt`` (s); ``times`` (N,) = ``k dt``; ``positions`` (N, 3) m; ``quaternions`` (N, 4) xyzw,
    sign-continuous; ``angles`` (N, 6) rad, continuous (first row unwrapped next to the start
    angles); ``velocities`` (N, 6) drive rates rad/s; ``linear_velocities`` and
    ``angular_velocities`` (N, 3) the platform twist (base frame); ``duration`` = ``times[-1]``;
    ``arrival_indices`` the sample index at which each waypoint is reached (one entry for a
    single goal). The first sample is the start, the last is exactly the goal.
    """

    dt: float
    times: FloatArray
    positions: FloatArray
    quaternions: FloatArray
    angles: FloatArray
    velocities: FloatArray
    linear_velocities: FloatArray
    angular_velocities: FloatArray
    arrival_indices: tuple[int, ...]

    @property
    def duration(self) -> float:
        """Time of the last sample (s); 0 for a 1-sample trajectory."""
        return float(self.times[-1])

    def __len__(self) -> int:
        return int(self.times.shape[0])

    def index_at(self, t: float) -> int:
        """Index of the sample nearest ``t`` (s from the start), clamped to the trajectory."""
        if not math.isfinite(t):
            raise ValueError(f"t must be finite, got {t!r}")
        return int(min(max(round(t / self.dt), 0), len(self) - 1))

    def pose(self, k: int) -> Pose:
        """The platform pose of sample ``k``."""
        return Pose(tuple(self.positions[k]), tuple(self.quaternions[k]))

    def state_at(
        self, t: float
    ) -> tuple[Pose, tuple[tuple[float, float, float], tuple[float, float, float]]]:
        """``(pose, (v, omega))`` of the sample nearest ``t``: the start state of a preemption.

        Pass the twist as ``start_twist`` and ``angles[index_at(t)]`` as ``start_angles``.
        """
        k = self.index_at(t)
        v = self.linear_velocities[k]
        w = self.angular_velocities[k]
        return self.pose(k), (
            (float(v[0]), float(v[1]), float(v[2])),
            (float(w[0]), float(w[1]), float(w[2])),
        )


# ------------------------------------------------------------------------------ vector helpers
def _qmul(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton product of quaternions (..., 4) xyzw: the rotation ``a`` after ``b``."""
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def _qexp(rotvec: FloatArray) -> FloatArray:
    """Quaternions (N, 4) of rotation vectors (N, 3)."""
    angle = np.sqrt(np.einsum("ij,ij->i", rotvec, rotvec))
    k = 0.5 * np.sinc(angle / (2.0 * math.pi))  # sin(angle / 2) / angle, also at 0
    return np.column_stack([rotvec * k[:, None], np.cos(0.5 * angle)])


def _rotate(q: FloatArray, v: FloatArray) -> FloatArray:
    """Rotate the vector ``v`` (3,) by each quaternion of ``q`` (N, 4)."""
    u = q[:, :3]
    t = 2.0 * np.cross(u, v)
    return np.asarray(v + q[:, 3:4] * t + np.cross(u, t), dtype=np.float64)


def _quintic(u: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Minimum-jerk ``s(u)`` and its first three derivatives in ``u``."""
    v = 1.0 - u
    return (
        u**3 * (10.0 + u * (-15.0 + 6.0 * u)),
        30.0 * u * u * v * v,
        60.0 * u * v * (1.0 - 2.0 * u),
        60.0 * (1.0 - 6.0 * u + 6.0 * u * u),
    )


def _blend(u: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``b(u) = u (1 - u)^3 (1 + 3u)`` and its derivatives; all zero for ``u >= 1``."""
    on = u < 1.0
    u2 = u * u
    b0 = u * (1.0 + u2 * (-6.0 + u * (8.0 - 3.0 * u)))
    b1 = 1.0 + u2 * (-18.0 + u * (32.0 - 15.0 * u))
    b2 = u * (-36.0 + u * (96.0 - 60.0 * u))
    b3 = -36.0 + u * (192.0 - 180.0 * u)
    return (
        np.where(on, b0, 0.0),
        np.where(on, b1, 0.0),
        np.where(on, b2, 0.0),
        np.where(on, b3, 0.0),
    )


_UB = np.linspace(0.0, 1.0, 100001)
_B2_MAX = float(np.max(np.abs(_blend(_UB[:-1])[2])))  # about 3.94
_B3_MAX = float(np.max(np.abs(_blend(_UB[:-1])[3])))  # 36, at u = 0


# ------------------------------------------------------------------------------------ segments
@dataclass
class _Segment:
    """One straight-line / fixed-axis-rotation piece, from rest to rest."""

    dp: FloatArray  # (3,) m
    rotvec: FloatArray  # (3,) theta * n, base frame; theta may exceed pi after merging
    goal: Pose
    waypoint: int  # 1-based index of the waypoint it ends at
    arrival: float | None

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.dp))

    @property
    def angle(self) -> float:
        return float(np.linalg.norm(self.rotvec))

    def is_zero(self) -> bool:
        return self.length <= _ZERO and self.angle <= _ZERO


@dataclass
class _Blend:
    v0: FloatArray
    w0: FloatArray
    tb: float


@dataclass
class _Samples:
    positions: FloatArray
    quaternions: FloatArray
    lin: tuple[FloatArray, FloatArray, FloatArray]  # v, a, jerk (N, 3)
    ang: tuple[FloatArray, FloatArray, FloatArray]


def _relative_rotation(q0: Sequence[float], q1: Sequence[float]) -> FloatArray:
    """Shortest rotation vector (base frame) taking orientation ``q0`` to ``q1``."""
    r = _qmul(np.asarray(q1, dtype=np.float64), np.asarray(q0, dtype=np.float64) * [-1, -1, -1, 1])
    if r[3] < 0.0:
        r = -r
    s = float(np.linalg.norm(r[:3]))
    if s < 1e-300:
        return np.zeros(3)
    angle = 2.0 * math.atan2(s, float(r[3]))
    return np.asarray(r[:3] * (angle / s), dtype=np.float64)


def _parallel(a: _Segment, b: _Segment) -> bool:
    """True when ``b`` continues ``a`` in the same 6-D direction (positive multiple)."""
    wa = np.concatenate([a.dp, a.rotvec])
    wb = np.concatenate([b.dp, b.rotvec])
    lam = float(wa @ wb) / float(wa @ wa)
    if not lam > 0.0:
        return False
    res = wb - lam * wa
    return bool(
        np.linalg.norm(res[:3]) <= 1e-9 * np.linalg.norm(wb[:3]) + _ZERO
        and np.linalg.norm(res[3:]) <= 1e-9 * np.linalg.norm(wb[3:]) + _ZERO
    )


def _evaluate(
    p0: FloatArray,
    q0: FloatArray,
    seg: _Segment,
    duration: float,
    tau: FloatArray,
    blend: _Blend | None,
    derivatives: bool = True,
) -> _Samples:
    """Poses (and exact twist, acceleration and jerk) of a segment at local times ``tau``."""
    n = tau.shape[0]
    if duration > 0.0:
        s, s1, s2, s3 = _quintic(tau / duration)
        s1, s2, s3 = s1 / duration, s2 / duration**2, s3 / duration**3
    else:
        s, s1, s2, s3 = (np.zeros(n) for _ in range(4))
    theta = seg.angle
    axis = seg.rotvec / theta if theta > 0.0 else np.array([0.0, 0.0, 1.0])
    pos = p0 + s[:, None] * seg.dp
    quat = _qmul(_qexp(s[:, None] * seg.rotvec), q0)
    zeros = np.zeros((n, 3))
    if not derivatives:
        lin = ang = (zeros, zeros, zeros)
        if blend is not None:
            c = blend.tb * _blend(tau / blend.tb)[0]
            pos = pos + c[:, None] * blend.v0
            quat = _qmul(_qexp(c[:, None] * blend.w0), quat)
        return _Samples(pos, quat, lin, ang)
    lin = (s1[:, None] * seg.dp, s2[:, None] * seg.dp, s3[:, None] * seg.dp)
    ang = (
        (theta * s1)[:, None] * axis,
        (theta * s2)[:, None] * axis,
        (theta * s3)[:, None] * axis,
    )
    if blend is not None:
        tb = blend.tb
        b0, b1, b2, b3 = _blend(tau / tb)
        c, c1, c2, c3 = tb * b0, b1, b2 / tb, b3 / (tb * tb)
        v0, w0 = blend.v0, blend.w0
        pos = pos + c[:, None] * v0
        lin = (
            lin[0] + c1[:, None] * v0,
            lin[1] + c2[:, None] * v0,
            lin[2] + c3[:, None] * v0,
        )
        qb = _qexp(c[:, None] * w0)
        quat = _qmul(qb, quat)
        # omega = w0 c' + theta s' a(t), a = Exp(w0 c) n turning about w0 at the rate c'.
        a = _rotate(qb, axis)
        wxa = np.cross(w0, a)
        wwxa = np.cross(w0, wxa)
        ts1, ts2, ts3 = theta * s1, theta * s2, theta * s3
        ang = (
            c1[:, None] * w0 + ts1[:, None] * a,
            c2[:, None] * w0 + ts2[:, None] * a + (ts1 * c1)[:, None] * wxa,
            c3[:, None] * w0
            + ts3[:, None] * a
            + (2.0 * ts2 * c1 + ts1 * c2)[:, None] * wxa
            + (ts1 * c1 * c1)[:, None] * wwxa,
        )
    return _Samples(pos, quat, lin, ang)


def _kinematic_duration(seg: _Segment, lim: MotionLimits) -> tuple[float, str]:
    """Smallest quintic duration meeting the platform limits, and the limit that binds."""
    best, name = 0.0, "none"
    for dist, v, a, j, names in (
        (
            seg.length,
            lim.linear_velocity,
            lim.linear_acceleration,
            lim.linear_jerk,
            ("linear_velocity", "linear_acceleration", "linear_jerk"),
        ),
        (
            seg.angle,
            lim.angular_velocity,
            lim.angular_acceleration,
            lim.angular_jerk,
            ("angular_velocity", "angular_acceleration", "angular_jerk"),
        ),
    ):
        if dist <= 0.0:
            continue
        for t, nm in zip(
            (_S1_MAX * dist / v, math.sqrt(_S2_MAX * dist / a), (_S3_MAX * dist / j) ** (1 / 3)),
            names,
            strict=True,
        ):
            if t > best:
                best, name = t, nm
    return best, name


def _blend_duration(blend_v0: FloatArray, blend_w0: FloatArray, lim: MotionLimits) -> float:
    sv = float(np.linalg.norm(blend_v0))
    sw = float(np.linalg.norm(blend_w0))
    return max(
        _B2_MAX * sv / lim.linear_acceleration,
        math.sqrt(_B3_MAX * sv / lim.linear_jerk),
        _B2_MAX * sw / lim.angular_acceleration,
        math.sqrt(_B3_MAX * sw / lim.angular_jerk),
    )


def _platform_excess(smp: _Samples, lim: MotionLimits) -> tuple[float, str, float, float]:
    """Largest time-stretch ratio the platform limits ask for: (ratio, key, value, limit)."""
    worst = (0.0, "", 0.0, 0.0)
    for arrays, limits, keys in (
        (
            smp.lin,
            (lim.linear_velocity, lim.linear_acceleration, lim.linear_jerk),
            ("linear_velocity", "linear_acceleration", "linear_jerk"),
        ),
        (
            smp.ang,
            (lim.angular_velocity, lim.angular_acceleration, lim.angular_jerk),
            ("angular_velocity", "angular_acceleration", "angular_jerk"),
        ),
    ):
        for order, (arr, limit, key) in enumerate(zip(arrays, limits, keys, strict=True)):
            peak = float(np.sqrt(np.max(np.einsum("ij,ij->i", arr, arr))))
            ratio = (peak / limit) ** (1.0 / (order + 1))
            if ratio > worst[0]:
                worst = (ratio, key, peak, limit)
    return worst


def _pose_text(pos: FloatArray, quat: FloatArray) -> str:
    q = quat / np.linalg.norm(quat)
    r, p, y = (math.degrees(a) for a in rpy_from_matrix(matrix_from_quaternion(tuple(q))))
    return (
        f"x={pos[0]:.4f}, y={pos[1]:.4f}, z={pos[2]:.4f} m, "
        f"roll={r:.2f}, pitch={p:.2f}, yaw={y:.2f} deg"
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


# ------------------------------------------------------------------------------------ planning
def _parse_twist(twist: Any, lim: MotionLimits) -> tuple[FloatArray, FloatArray] | None:
    if twist is None:
        return None
    try:
        flat = np.asarray(
            [float(x) for part in twist for x in (part if np.ndim(part) else [part])],
            dtype=np.float64,
        )
    except (TypeError, ValueError):
        raise MotionError(
            f"start_twist must be (v, omega) or 6 numbers, got {twist!r}", key="start_twist"
        ) from None
    if flat.shape != (6,) or not np.isfinite(flat).all():
        raise MotionError(
            f"start_twist must be 6 finite numbers (v m/s, omega rad/s), got {flat.tolist()}",
            key="start_twist",
        )
    out: list[FloatArray] = []
    for vec, limit, key, unit in (
        (flat[:3], lim.linear_velocity, "linear_velocity", "m/s"),
        (flat[3:], lim.angular_velocity, "angular_velocity", "rad/s"),
    ):
        speed = float(np.linalg.norm(vec))
        if speed > limit * (1.0 + 1e-6):
            raise MotionError(
                f"start_twist: speed {speed:.4g} {unit} exceeds {key} {limit:.4g}", key=key
            )
        # Round-off of a previous plan (<= 1e-6 relative) is clipped, not rejected.
        out.append(vec * (limit / speed) if speed > limit else vec)
    if not (out[0].any() or out[1].any()):
        return None
    return out[0], out[1]


def _check_common(
    geometry: Geometry, start_pose: Pose, limits: MotionLimits, dt: float, start_angles: Any
) -> FloatArray:
    if not isinstance(geometry, Geometry):
        raise TypeError(f"geometry must be a Geometry, got {type(geometry).__name__}")
    if not isinstance(start_pose, Pose):
        raise TypeError(f"start_pose must be a Pose, got {type(start_pose).__name__}")
    if not isinstance(limits, MotionLimits):
        raise TypeError(f"limits must be MotionLimits, got {type(limits).__name__}")
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not (0.0 < dt < math.inf):
        raise MotionError(f"dt must be a finite time > 0 s, got {dt!r}", key="dt")
    try:
        a0 = np.asarray(start_angles, dtype=np.float64)
    except (TypeError, ValueError):
        raise MotionError(
            f"start_angles must be 6 drive angles, got {start_angles!r}", key="start_angles"
        ) from None
    if a0.shape != (6,) or not np.isfinite(a0).all():
        raise MotionError(
            f"start_angles must be 6 finite drive angles (rad), got {start_angles!r}",
            key="start_angles",
        )
    return a0


def plan_path(
    geometry: Geometry,
    start_pose: Pose,
    waypoints: Sequence[tuple[Pose, float | None]],
    limits: MotionLimits,
    *,
    dt: float,
    start_angles: Sequence[float],
    start_twist: Any = None,
    _label: str = "waypoint",
) -> Trajectory:
    """Plan through ``waypoints`` = ``[(pose, arrival_s or None), ...]`` from ``start_pose``.

    Arrival times are relative to the start and must increase; ``None`` means as early as the
    limits allow. A time is honoured to the nearest sample (``dt``); one too early for the limits
    raises :class:`MotionError` naming the waypoint and the earliest feasible arrival. Segments
    stop at each waypoint where the direction changes (straight lines cannot be joined at a corner
    with a non-zero velocity) and pass through waypoints on a straight run with one rotation axis
    (e.g. multi-turn yaw in steps below 180 degrees) without slowing down. Drive angles stay
    continuous over the whole path. ``start_twist`` = ``(v, omega)`` (m/s, rad/s, base frame) of
    the current setpoint blends a preempted motion in with continuous velocity (module docs).
    Every sample is checked before the trajectory is returned; see the module docstring.
    """
    a0 = _check_common(geometry, start_pose, limits, dt, start_angles)
    dt = float(dt)
    twist = _parse_twist(start_twist, limits)
    label = _label
    segs: list[_Segment] = []
    prev = start_pose
    last_time = 0.0
    for i, item in enumerate(waypoints, start=1):
        try:
            pose, arrival = item
        except (TypeError, ValueError):
            raise MotionError(
                f"waypoint {i}: must be (Pose, arrival time or None), got {item!r}", waypoint=i
            ) from None
        if not isinstance(pose, Pose):
            raise MotionError(
                f"waypoint {i}: pose must be a Pose, got {type(pose).__name__}", waypoint=i
            )
        if arrival is not None:
            if isinstance(arrival, bool) or not isinstance(arrival, (int, float)):
                raise MotionError(f"waypoint {i}: arrival time must be a number of seconds or None")
            arrival = float(arrival)
            if not math.isfinite(arrival) or arrival <= last_time:
                raise MotionError(
                    f"waypoint {i}: arrival time {arrival!r} s must be finite and after the "
                    f"previous one ({last_time:.3f} s)",
                    waypoint=i,
                )
            last_time = arrival
        dp = np.asarray(pose.position, dtype=np.float64) - np.asarray(prev.position)
        rotvec = _relative_rotation(prev.quaternion, pose.quaternion)
        segs.append(_Segment(dp, rotvec, pose, i, arrival))
        prev = pose
    if not segs:
        raise MotionError("a path needs at least one waypoint")

    # Merge: a free zero-length segment folds into its predecessor; a free waypoint inside a
    # straight run with one rotation axis is passed through without stopping.
    merged: list[_Segment] = []
    for seg in segs:
        if merged and merged[-1].arrival is None:
            last = merged[-1]
            if seg.is_zero() or last.is_zero() or _parallel(last, seg):
                merged[-1] = _Segment(
                    last.dp + seg.dp, last.rotvec + seg.rotvec, seg.goal, seg.waypoint, seg.arrival
                )
                continue
        merged.append(seg)
    arrivals: list[int] = [0] * len(segs)

    planner = _Planner(geometry, limits, dt, label)
    p = np.asarray(start_pose.position, dtype=np.float64)
    q = np.asarray(start_pose.quaternion, dtype=np.float64)
    try:
        first = np.asarray(inverse(geometry, start_pose, reference=a0.tolist()), dtype=np.float64)
    except ValueError as exc:
        raise MotionError(f"start pose is infeasible: {exc}", key="start_pose") from None
    pos_parts = [p[None, :]]
    quat_parts = [q[None, :]]
    ang_parts = [first[None, :]]
    vel_parts: list[FloatArray] = []
    lin_parts: list[FloatArray] = []
    angv_parts: list[FloatArray] = []
    a_prev = first
    n0 = 0
    blend0 = twist
    for seg in merged:
        if seg.is_zero() and seg.arrival is None and blend0 is None:
            continue  # only a path that goes nowhere: one sample (below)
        res = planner.plan_segment(p, q, a_prev, seg, n0, blend0)
        smp = res.samples
        # End exactly at the waypoint pose (quaternion sign kept continuous).
        goal_q = np.asarray(seg.goal.quaternion, dtype=np.float64)
        if float(goal_q @ smp.quaternions[-1]) < 0.0:
            goal_q = -goal_q
        smp.positions[-1] = seg.goal.position
        smp.quaternions[-1] = goal_q
        res.angles[-1] = inverse(geometry, seg.goal, reference=res.angles[-2].tolist())
        lin_v = smp.lin[0].copy()
        ang_v = smp.ang[0].copy()
        lin_v[-1] = 0.0
        ang_v[-1] = 0.0
        if not vel_parts:
            vel_parts.append(res.velocities[:1])
            lin_parts.append(lin_v[:1])
            angv_parts.append(ang_v[:1])
        pos_parts.append(smp.positions[1:])
        quat_parts.append(smp.quaternions[1:])
        ang_parts.append(res.angles[1:])
        vel_parts.append(res.velocities[1:])
        lin_parts.append(lin_v[1:])
        angv_parts.append(ang_v[1:])
        n0 += res.m
        arrivals[seg.waypoint - 1] = n0
        p = np.asarray(seg.goal.position, dtype=np.float64)
        q = goal_q
        a_prev = res.angles[-1]
        blend0 = None
    if not vel_parts:  # no motion at all: one sample, exactly the goal
        goal = segs[-1].goal
        gq = np.asarray(goal.quaternion, dtype=np.float64)
        if float(gq @ quat_parts[0][0]) < 0.0:
            gq = -gq
        pos_parts = [np.asarray(goal.position, dtype=np.float64)[None, :]]
        quat_parts = [gq[None, :]]
        ang_parts = [
            np.asarray(inverse(geometry, goal, reference=a0.tolist()), dtype=np.float64)[None, :]
        ]
        vel_parts = [np.zeros((1, 6))]
        lin_parts = [np.zeros((1, 3))]
        angv_parts = [np.zeros((1, 3))]
    # Waypoints merged into a run are reached inside it: give them the index of the run's end.
    for i in range(len(arrivals) - 2, -1, -1):
        if arrivals[i] == 0 and segs[i].arrival is None:
            arrivals[i] = arrivals[i + 1]
    positions = np.concatenate(pos_parts)
    arrays = {
        "times": np.arange(positions.shape[0], dtype=np.float64) * dt,
        "positions": positions,
        "quaternions": np.concatenate(quat_parts),
        "angles": np.concatenate(ang_parts),
        "velocities": np.concatenate(vel_parts),
        "linear_velocities": np.concatenate(lin_parts),
        "angular_velocities": np.concatenate(angv_parts),
    }
    for arr in arrays.values():
        arr.setflags(write=False)
    return Trajectory(dt=dt, arrival_indices=tuple(arrivals), **arrays)


def plan_motion(
    geometry: Geometry,
    start_pose: Pose,
    goal_pose: Pose,
    limits: MotionLimits,
    *,
    dt: float,
    start_angles: Sequence[float],
    start_twist: Any = None,
) -> Trajectory:
    """Plan from ``start_pose`` (drive angles ``start_angles``) to ``goal_pose``.

    A straight line in position and a slerp (the shortest rotation, at most 180 degrees) in
    orientation; yaw turns beyond 180 degrees need several goals or :func:`plan_path`. The time law
    is the minimum-jerk quintic with the smallest duration meeting the platform limits, stretched
    if a drive limit binds (module docstring). ``start_twist`` = ``(v, omega)`` (m/s, rad/s, base
    frame), non-zero when a running motion is preempted: the new motion starts from the current
    setpoint with continuous position and velocity. Every sample is solved and checked before
    anything is returned; an infeasible sample or an unmeetable limit raises :class:`MotionError`.
    The last sample is exactly ``goal_pose``; goal == start with no twist gives one sample.
    """
    if not isinstance(goal_pose, Pose):
        raise TypeError(f"goal_pose must be a Pose, got {type(goal_pose).__name__}")
    return plan_path(
        geometry,
        start_pose,
        [(goal_pose, None)],
        limits,
        dt=dt,
        start_angles=start_angles,
        start_twist=start_twist,
        _label="goal",
    )
