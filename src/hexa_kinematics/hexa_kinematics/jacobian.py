"""Velocity kinematics: the 6x6 Jacobian between platform twist and drive rates.

Convention: the twist ``xi = (v, omega)`` is the linear velocity of the platform origin and the
angular velocity, both in ``hexa_base`` (m/s, rad/s). :func:`jacobian` returns ``J`` with
``qdot = J @ xi`` (rad/s, drive order drive_a1..drive_b3); the platform twist for given drive rates
is ``np.linalg.solve(J, qdot)``.

Row ``k`` (carriage ``k`` at ``A = R (cos q, sin q, 0)`` joined to vertex ``C``) comes from
differentiating ``|C - A|^2 = l^2``: ``(C - A) . (v + omega x (C - p)) = R qdot (C - A) . t`` with
``t = (-sin q, cos q, 0)`` the ring tangent.

The condition number is taken of the dimensionless Jacobian ``R J diag(1, 1, 1, 1/L, 1/L, 1/L)``
(carriage speed in m/s per platform speed in m/s, with the platform circumradius ``L = a / sqrt 3``
as characteristic length for rotation), so it does not depend on the choice of units. It is
``inf`` at a singularity.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from .geometry import Geometry
from .inverse import inverse, inverse_batch
from .pose import Pose

FloatArray = npt.NDArray[np.float64]


def jacobian(geometry: Geometry, pose: Pose, angles: Sequence[float] | None = None) -> FloatArray:
    """``J`` (6x6) with ``qdot = J @ (v, omega)`` at ``pose``.

    ``angles`` are the drive angles at ``pose`` if known (else solved with :func:`inverse`, which
    raises :class:`UnreachableError` for an infeasible pose). At a drive singularity (a rod normal
    to the ring tangent) the rows are ``inf``.
    """
    q = inverse(geometry, pose) if angles is None else angles
    p = np.asarray(pose.position, dtype=np.float64)
    rot = np.asarray(pose.rotation_matrix(), dtype=np.float64)
    R = geometry.ring_radius
    J = np.empty((6, 6), dtype=np.float64)
    for i, (cx, cy) in enumerate(geometry.vertices_local):
        arm = rot @ np.array([cx, cy, 0.0])  # C - p
        c = p + arm
        for k in (2 * i, 2 * i + 1):
            a = np.array([R * math.cos(q[k]), R * math.sin(q[k]), 0.0])
            t = np.array([-math.sin(q[k]), math.cos(q[k]), 0.0])
            rod = c - a
            den = R * float(rod @ t)
            with np.errstate(divide="ignore", invalid="ignore"):
                J[k, :3] = rod / den
                J[k, 3:] = np.cross(arm, rod) / den
    return J


def condition_number(
    geometry: Geometry, pose: Pose, angles: Sequence[float] | None = None
) -> float:
    """Condition number (>= 1, ``inf`` at a singularity) of the dimensionless Jacobian."""
    J = jacobian(geometry, pose, angles)
    if not np.all(np.isfinite(J)):
        return math.inf
    L = geometry.platform_radius
    Jh = geometry.ring_radius * J * np.array([1.0, 1.0, 1.0, 1.0 / L, 1.0 / L, 1.0 / L])
    s = np.linalg.svd(Jh, compute_uv=False)
    return math.inf if s[-1] <= 0.0 else float(s[0] / s[-1])


def condition_number_batch(
    geometry: Geometry, positions: npt.ArrayLike, quaternions: npt.ArrayLike
) -> FloatArray:
    """Condition numbers for ``N`` poses; NaN where the pose is infeasible (see inverse_batch)."""
    P = np.asarray(positions, dtype=np.float64)
    Q = np.asarray(quaternions, dtype=np.float64)
    q, valid = inverse_batch(geometry, P, Q)
    n = P.shape[0]
    out = np.full(n, np.nan)
    idx = np.flatnonzero(valid)
    if idx.size == 0:
        return out
    P, Q, q = P[idx], Q[idx], q[idx]
    Q = Q / np.linalg.norm(Q, axis=1, keepdims=True)
    x, y, z, w = Q.T
    rot = np.empty((idx.size, 3, 3))
    rot[:, 0, 0] = 1 - 2 * (y * y + z * z)
    rot[:, 0, 1] = 2 * (x * y - w * z)
    rot[:, 0, 2] = 2 * (x * z + w * y)
    rot[:, 1, 0] = 2 * (x * y + w * z)
    rot[:, 1, 1] = 1 - 2 * (x * x + z * z)
    rot[:, 1, 2] = 2 * (y * z - w * x)
    rot[:, 2, 0] = 2 * (x * z - w * y)
    rot[:, 2, 1] = 2 * (y * z + w * x)
    rot[:, 2, 2] = 1 - 2 * (x * x + y * y)
    R = geometry.ring_radius
    L = geometry.platform_radius
    J = np.empty((idx.size, 6, 6))
    for i, (cx, cy) in enumerate(geometry.vertices_local):
        arm = rot @ np.array([cx, cy, 0.0])
        c = P + arm
        for k in (2 * i, 2 * i + 1):
            cq, sq = np.cos(q[:, k]), np.sin(q[:, k])
            rod = c - np.stack([R * cq, R * sq, np.zeros_like(cq)], axis=1)
            den = (-rod[:, 0] * sq + rod[:, 1] * cq)[:, None]
            with np.errstate(divide="ignore", invalid="ignore"):
                J[:, k, :3] = rod / den  # times R (dimensionless) cancels R in den
                J[:, k, 3:] = np.cross(arm, rod) / den / L
    finite = np.isfinite(J).all(axis=(1, 2))
    cond = np.full(idx.size, np.inf)
    if finite.any():
        s = np.linalg.svd(J[finite], compute_uv=False)
        with np.errstate(divide="ignore"):
            cond[finite] = s[:, 0] / s[:, -1]
    out[idx] = cond
    return out
