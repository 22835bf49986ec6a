"""Segments and blends: sampling a piece of motion and the durations its limits allow."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..pose import Pose, matrix_from_quaternion, rpy_from_matrix
from .limits import (
    _S1_MAX,
    _S2_MAX,
    _S3_MAX,
    _ZERO,
    FloatArray,
    MotionLimits,
)
from .profiles import _B2_MAX, _B3_MAX, _blend, _qexp, _qmul, _quintic, _rotate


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
