"""Platform pose and rotation conventions.

A :class:`Pose` is the pose of ``hexa_platform`` in ``hexa_base``: a position in metres and a unit
quaternion ``(x, y, z, w)`` (scalar last, as in ROS messages). Roll, pitch and yaw follow
``Rot = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (the seed paper's ``M = Mphi Mtheta Mpsi``), i.e. extrinsic
rotations about the base x, then y, then z axes. Rotation matrices are row-major 3x3 nested tuples
in the pure-Python helpers (they are ~27x faster than numpy for single poses).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
Quaternion = tuple[float, float, float, float]
Vector3 = tuple[float, float, float]

#: A quaternion whose norm differs from 1 by more than this is rejected, not silently normalised.
QUATERNION_NORM_TOLERANCE = 1e-2


def _check_vector(name: str, values: Sequence[float], n: int) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n} numbers, got {values!r}") from None
    if len(out) != n:
        raise ValueError(f"{name} must have {n} elements, got {len(out)}")
    for v in out:
        if not math.isfinite(v):
            raise ValueError(f"{name} must be finite, got {out}")
    return out


def normalize_quaternion(q: Sequence[float]) -> Quaternion:
    """Return ``q`` (x, y, z, w) scaled to unit norm, or raise ``ValueError`` if it is malformed.

    Rejected: wrong length, NaN/inf, a zero quaternion, and a norm further than
    :data:`QUATERNION_NORM_TOLERANCE` from 1 (likely not a rotation at all).
    """
    x, y, z, w = _check_vector("quaternion (x, y, z, w)", q, 4)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if n < 1e-9:
        raise ValueError("quaternion (x, y, z, w) is zero; a rotation needs a unit quaternion")
    if abs(n - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise ValueError(
            f"quaternion (x, y, z, w) must have unit norm (within {QUATERNION_NORM_TOLERANCE}), "
            f"got norm {n:.6g}"
        )
    return (x / n, y / n, z / n, w / n)


def matrix_from_quaternion(q: Sequence[float]) -> Matrix3:
    """Rotation matrix of a unit quaternion ``(x, y, z, w)`` (not re-normalised here)."""
    x, y, z, w = q
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return (
        (1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)),
        (2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)),
        (2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)),
    )


def quaternion_from_matrix(m: Sequence[Sequence[float]]) -> Quaternion:
    """Unit quaternion ``(x, y, z, w)`` with ``w >= 0`` of a rotation matrix (Shepperd's method)."""
    m00, m01, m02 = m[0][0], m[0][1], m[0][2]
    m10, m11, m12 = m[1][0], m[1][1], m[1][2]
    m20, m21, m22 = m[2][0], m[2][1], m[2][2]
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        w, x, y, z = (m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        w, x, y, z = (m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        w, x, y, z = (m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    n = math.sqrt(x * x + y * y + z * z + w * w)
    return (x / n, y / n, z / n, w / n)


def quaternion_from_rpy(roll: float, pitch: float, yaw: float) -> Quaternion:
    """Quaternion ``(x, y, z, w)`` of ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    cr, sr = math.cos(roll * 0.5), math.sin(roll * 0.5)
    cp, sp = math.cos(pitch * 0.5), math.sin(pitch * 0.5)
    cy, sy = math.cos(yaw * 0.5), math.sin(yaw * 0.5)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def rpy_from_matrix(m: Sequence[Sequence[float]]) -> Vector3:
    """``(roll, pitch, yaw)`` of ``m = Rz(yaw) @ Ry(pitch) @ Rx(roll)``; pitch in [-pi/2, pi/2]."""
    sp = -m[2][0]
    sp = 1.0 if sp > 1.0 else (-1.0 if sp < -1.0 else sp)
    pitch = math.asin(sp)
    if abs(sp) < 1.0 - 1e-12:
        roll = math.atan2(m[2][1], m[2][2])
        yaw = math.atan2(m[1][0], m[0][0])
    else:  # gimbal lock: put all of the z rotation into yaw
        roll = 0.0
        yaw = math.atan2(-m[0][1], m[1][1])
    return (roll, pitch, yaw)


@dataclass(frozen=True, slots=True)
class Pose:
    """Pose of ``hexa_platform`` in ``hexa_base``.

    ``position`` is ``(x, y, z)`` in metres; ``quaternion`` is ``(x, y, z, w)``, stored normalised.
    Construction validates: NaN/inf, a wrong length, a zero or far-from-unit quaternion raise
    ``ValueError`` with the reason.
    """

    position: Vector3
    quaternion: Quaternion = (0.0, 0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        p = _check_vector("position (x, y, z)", self.position, 3)
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "quaternion", normalize_quaternion(self.quaternion))

    @classmethod
    def _trusted(cls, position: Vector3, quaternion: Quaternion) -> Pose:
        """Build without validation (inputs computed by this package, already unit and finite)."""
        obj = object.__new__(cls)
        object.__setattr__(obj, "position", position)
        object.__setattr__(obj, "quaternion", quaternion)
        return obj

    @classmethod
    def from_rpy(
        cls, x: float, y: float, z: float, roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0
    ) -> Pose:
        """Pose from a position (m) and roll, pitch, yaw (rad): Rot = Rz(yaw) Ry(pitch) Rx(roll)."""
        for name, v in (("roll", roll), ("pitch", pitch), ("yaw", yaw)):
            if not math.isfinite(float(v)):
                raise ValueError(f"{name} must be finite, got {v!r}")
        return cls((x, y, z), quaternion_from_rpy(float(roll), float(pitch), float(yaw)))

    def rpy(self) -> Vector3:
        """``(roll, pitch, yaw)`` in rad; yaw in (-pi, pi] (a pose does not count turns)."""
        return rpy_from_matrix(self.rotation_matrix())

    def rotation_matrix(self) -> Matrix3:
        """3x3 rotation matrix (nested tuples, row-major) of the orientation."""
        return matrix_from_quaternion(self.quaternion)

    def distance(self, other: Pose) -> tuple[float, float]:
        """``(translation distance m, rotation angle rad)`` between two poses."""
        dx = [a - b for a, b in zip(self.position, other.position, strict=True)]
        x1, y1, z1, w1 = self.quaternion
        x2, y2, z2, w2 = other.quaternion
        # r = conj(q1) * q2; angle = 2 atan2(|r_xyz|, |r_w|) (accurate near zero, unlike acos).
        rw = w1 * w2 + x1 * x2 + y1 * y2 + z1 * z2
        rx = w1 * x2 - x1 * w2 - y1 * z2 + z1 * y2
        ry = w1 * y2 + x1 * z2 - y1 * w2 - z1 * x2
        rz = w1 * z2 - x1 * y2 + y1 * x2 - z1 * w2
        angle = 2.0 * math.atan2(math.sqrt(rx * rx + ry * ry + rz * rz), abs(rw))
        return (math.sqrt(sum(d * d for d in dx)), angle)
