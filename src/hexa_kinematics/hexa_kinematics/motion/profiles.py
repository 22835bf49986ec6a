"""Quaternion helpers over arrays, and the time laws: the quintic and the preemption blend."""

from __future__ import annotations

import math

import numpy as np

from .limits import FloatArray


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
