"""Timed paths: a smooth motion through poses given with their times (ROS-free).

:func:`plan_timed_path` is for sampled trajectories (a circle, a sweep, a recorded motion):
a list of ``(pose, t)`` with strictly increasing times. Unlike
:func:`~hexa_kinematics.motion.plan_path` it does not stop at the poses: it passes through every
pose at its time on a C2 curve. End the path at rest (the curve is clamped to zero velocity at
the last pose, so a path that ends at speed is braked hard over its last interval).

Curve
    Position: a clamped cubic spline per coordinate through the start pose (t = 0) and the
    given poses; the first derivative at the start is the start velocity (zero, or the linear
    part of ``start_twist`` when a running motion is preempted) and zero at the end.
    Orientation: the same spline on roll, pitch and yaw (``Rz(yaw) Ry(pitch) Rx(roll)``, each
    unwrapped from pose to pose, so a yaw turn of any number of revolutions is one smooth
    motion), clamped to the start rates and to zero at the end. Poses are matched exactly at
    their times (times are rounded to the sample grid ``dt``). Pitch must stay away from
    +-90 degrees (the mechanism cannot get near it).

Checks (every sample, before anything is returned; :class:`MotionError` names the time, the
pose and the limit): reachability with :func:`inverse_batch` (``continuous=True`` from
``start_angles``), platform linear and angular velocity and acceleration, drive velocity and
acceleration. A timed path is never stretched: its times are the user's, so a path too fast
for the limits is rejected with the limit that binds and how far over it is.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .geometry import JOINT_NAMES, Geometry
from .inverse import inverse, inverse_batch
from .motion import MotionError, MotionLimits, Trajectory
from .motion.limits import LIMIT_TOLERANCE, MAX_SAMPLES, FloatArray
from .motion.plan import _check_common, _parse_twist
from .motion.segments import _pose_text
from .pose import Pose, matrix_from_quaternion, rpy_from_matrix

__all__ = ["plan_timed_path"]


def _clamped_spline(
    t: FloatArray, y: FloatArray, d0: FloatArray, d1: FloatArray, s: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Value, first and second derivative at ``s`` of the clamped cubic spline through
    ``(t, y)`` (knots (n,), values (n, k)) with end slopes ``d0``, ``d1`` (k,)."""
    n = t.shape[0]
    h = np.diff(t)
    a = np.zeros((n, n))
    rhs = np.zeros((n, y.shape[1]))
    slope = np.diff(y, axis=0) / h[:, None]
    a[0, 0], a[0, 1] = 2.0 * h[0], h[0]
    rhs[0] = 6.0 * (slope[0] - d0)
    a[-1, -2], a[-1, -1] = h[-1], 2.0 * h[-1]
    rhs[-1] = 6.0 * (d1 - slope[-1])
    for i in range(1, n - 1):
        a[i, i - 1], a[i, i], a[i, i + 1] = h[i - 1], 2.0 * (h[i - 1] + h[i]), h[i]
        rhs[i] = 6.0 * (slope[i] - slope[i - 1])
    m = np.linalg.solve(a, rhs)  # second derivatives at the knots
    j = np.clip(np.searchsorted(t, s, side="right") - 1, 0, n - 2)
    hi = h[j][:, None]
    u = (s - t[j])[:, None]
    v = (t[j + 1] - s)[:, None]
    mi, mj = m[j], m[j + 1]
    yi, yj = y[j], y[j + 1]
    val = (
        (mi * v**3 + mj * u**3) / (6 * hi)
        + (yi / hi - mi * hi / 6) * v
        + (yj / hi - mj * hi / 6) * u
    )
    d1v = (-mi * v**2 + mj * u**2) / (2 * hi) - yi / hi + mi * hi / 6 + yj / hi - mj * hi / 6
    d2v = (mi * v + mj * u) / hi
    return val, d1v, d2v


def _quaternions_from_rpy(rpy: FloatArray) -> FloatArray:
    """Vectorised :func:`~hexa_kinematics.pose.quaternion_from_rpy` ((N, 3) -> (N, 4) xyzw)."""
    h = 0.5 * rpy
    cr, sr = np.cos(h[:, 0]), np.sin(h[:, 0])
    cp, sp = np.cos(h[:, 1]), np.sin(h[:, 1])
    cy, sy = np.cos(h[:, 2]), np.sin(h[:, 2])
    return np.column_stack(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ]
    )


def _rpy(q: Sequence[float]) -> FloatArray:
    return np.asarray(rpy_from_matrix(matrix_from_quaternion(tuple(q))), dtype=np.float64)


def _omega_from_rpy_rates(rpy: FloatArray, rates: FloatArray) -> FloatArray:
    """Angular velocity (base frame, (N, 3)) of ``Rz(y) Ry(p) Rx(r)`` moving at ``rates``."""
    p, y = rpy[:, 1], rpy[:, 2]
    dr, dp, dy = rates[:, 0], rates[:, 1], rates[:, 2]
    cp, sp, cy, sy = np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.column_stack([cy * cp * dr - sy * dp, sy * cp * dr + cy * dp, dy - sp * dr])


def _rpy_rates_from_omega(rpy: FloatArray, w: FloatArray) -> FloatArray:
    p, y = rpy[1], rpy[2]
    cp, sp, cy, sy = math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    dr = (cy * w[0] + sy * w[1]) / cp
    dp = -sy * w[0] + cy * w[1]
    dy = w[2] + sp * dr
    return np.array([dr, dp, dy])


def plan_timed_path(
    geometry: Geometry,
    start_pose: Pose,
    samples: Sequence[tuple[Pose, float]],
    limits: MotionLimits,
    *,
    dt: float,
    start_angles: Sequence[float],
    start_twist: Any = None,
) -> Trajectory:
    """Plan through ``samples = [(pose, t), ...]`` (t in s from now, increasing, > 0); see the
    module docstring. The last sample is held with zero velocity."""
    a0 = _check_common(geometry, start_pose, limits, dt, start_angles)
    dt = float(dt)
    if not samples:
        raise MotionError("the timed path has no poses")
    knots_t = [0.0]
    pos = [np.asarray(start_pose.position, dtype=np.float64)]
    rpy = [_rpy(start_pose.quaternion)]
    for i, item in enumerate(samples, start=1):
        try:
            pose, t = item
        except (TypeError, ValueError):
            raise MotionError(f"pose {i}: must be (Pose, time), got {item!r}", waypoint=i) from None
        if not isinstance(pose, Pose):
            raise MotionError(f"pose {i}: must be a Pose, got {type(pose).__name__}", waypoint=i)
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
            raise MotionError(f"pose {i}: time must be a finite number of seconds, got {t!r}")
        t = round(float(t) / dt) * dt
        if t <= knots_t[-1]:
            raise MotionError(
                f"pose {i}: time {float(item[1]):.4f} s is not after the previous one "
                f"({knots_t[-1]:.4f} s; times are rounded to dt = {dt:g} s and must increase)",
                waypoint=i,
            )
        r = _rpy(pose.quaternion)
        r = rpy[-1] + (r - rpy[-1] + math.pi) % (2.0 * math.pi) - math.pi  # unwrap
        knots_t.append(t)
        pos.append(np.asarray(pose.position, dtype=np.float64))
        rpy.append(r)
    n_samples = int(round(knots_t[-1] / dt)) + 1
    if n_samples > MAX_SAMPLES:
        raise MotionError(f"the timed path is too long: {n_samples} samples > {MAX_SAMPLES}")
    twist = _parse_twist(start_twist, limits)
    v0 = twist[0] if twist is not None else np.zeros(3)
    w0 = twist[1] if twist is not None else np.zeros(3)
    t_k = np.asarray(knots_t)
    times = np.arange(n_samples, dtype=np.float64) * dt
    p, v, acc = _clamped_spline(t_k, np.array(pos), v0, np.zeros(3), times)
    ang, dang, ddang = _clamped_spline(
        t_k, np.array(rpy), _rpy_rates_from_omega(rpy[0], w0), np.zeros(3), times
    )
    quats = _quaternions_from_rpy(ang)
    flip = np.cumprod(np.where(np.einsum("ij,ij->i", quats[1:], quats[:-1]) < 0, -1.0, 1.0))
    quats[1:] *= flip[:, None]  # sign-continuous
    omega = _omega_from_rpy_rates(ang, dang)
    # Angular acceleration: derivative of omega, by differences of the exact rates.
    alpha = np.gradient(omega, dt, axis=0) if n_samples > 1 else np.zeros((1, 3))
    p[-1], quats[-1] = pos[-1], np.asarray(samples[-1][0].quaternion)
    v[-1], omega[-1] = 0.0, 0.0

    angles, valid = inverse_batch(geometry, p, quats, reference=a0, continuous=True)
    if not valid.all():
        k = int(np.flatnonzero(~valid)[0])
        ref = a0 if k == 0 else angles[k - 1]
        try:
            inverse(geometry, Pose(tuple(p[k]), tuple(quats[k])), reference=ref)  # type: ignore[arg-type]
            reason = "fails the feasibility check (at a constraint boundary)"
        except ValueError as exc:
            reason = str(exc)
        raise MotionError(
            f"timed path rejected: sample at t = {times[k]:.3f} s "
            f"({_pose_text(p[k], quats[k])}): {reason}",
            time=float(times[k]),
        )
    vel = np.gradient(angles, dt, axis=0) if n_samples > 1 else np.zeros((1, 6))
    vel[-1] = 0.0
    dacc = np.diff(vel, axis=0) / dt if n_samples > 1 else np.zeros((1, 6))
    checks = [
        ("linear_velocity", np.linalg.norm(v, axis=1), limits.linear_velocity, "m/s", None),
        (
            "linear_acceleration",
            np.linalg.norm(acc, axis=1),
            limits.linear_acceleration,
            "m/s^2",
            None,
        ),
        ("angular_velocity", np.linalg.norm(omega, axis=1), limits.angular_velocity, "rad/s", None),
        (
            "angular_acceleration",
            np.linalg.norm(alpha, axis=1),
            limits.angular_acceleration,
            "rad/s^2",
            None,
        ),
        ("drive_velocity", np.abs(vel), limits.drive_velocity, "rad/s", 1),
        ("drive_acceleration", np.abs(dacc), limits.drive_acceleration, "rad/s^2", 1),
    ]
    for key, values, limit, unit, per_drive in checks:
        peak = float(values.max())
        if peak > limit * (1.0 + LIMIT_TOLERANCE):
            k = int(np.unravel_index(int(np.argmax(values)), values.shape)[0])
            what = key
            if per_drive is not None:
                what = f"{key} of {JOINT_NAMES[int(np.argmax(values[k]))]}"
            raise MotionError(
                f"timed path rejected: {what} {peak:.4g} {unit} exceeds the limit {limit:.4g} "
                f"({peak / limit:.2f}x) at t = {times[k]:.3f} s; give the poses later times",
                key=key,
                time=float(times[k]),
            )
    arrivals = tuple(int(round(t / dt)) for t in knots_t[1:])
    ro = np.asarray
    for a in (times, p, quats, angles, vel, v, omega):
        a.setflags(write=False)
    return Trajectory(dt, ro(times), p, quats, angles, vel, v, omega, arrivals)
