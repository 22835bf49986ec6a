"""plan_motion and plan_path: the entry points, with their argument checks."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..geometry import Geometry
from ..inverse import inverse
from ..pose import Pose
from .limits import (
    FloatArray,
    MotionError,
    MotionLimits,
)
from .planner import _Planner
from .segments import _parallel, _relative_rotation, _Segment
from .trajectory import Trajectory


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
    return Trajectory(
        dt, arrays["times"], arrays["positions"], arrays["quaternions"], arrays["angles"],
        arrays["velocities"], arrays["linear_velocities"], arrays["angular_velocities"],
        tuple(arrivals),
    )  # fmt: skip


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
