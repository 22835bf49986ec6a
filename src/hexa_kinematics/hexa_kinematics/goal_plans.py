"""A goal's checks and plans (ROS-free): the functions :class:`~.goal_stream.GoalStream` hands
to its planner, picklable, so :class:`~.planner_pool.PlannerPool` runs them in its worker.

:func:`plan_waypoints` checks and plans a path or timed-path goal, :func:`plan_pose_goal` a
pose goal (both check the drive torques when given a
:class:`~.dynamics.feasibility.TorqueCheck`); :func:`check_frame` and :func:`check_reachable`
are the checks a pose goal shares; :func:`braking_pose` is where a cancel's stop comes to rest
and :func:`plan_stop` plans it (with its efforts, never rejected for them).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .dynamics.feasibility import TorqueCheck
from .dynamics.model import DynamicsModel
from .errors import KinematicsError
from .geometry import Geometry
from .inverse import inverse
from .motion import MotionLimits, Trajectory, plan_motion, plan_path
from .motion.profiles import _qexp, _qmul
from .pose import Pose
from .timed_path import plan_timed_path
from .torque_plans import torque_checked, with_efforts

__all__ = [
    "FRAME", "Waypoint", "braking_pose", "check_frame", "check_reachable", "plan_pose_goal",
    "plan_stop", "plan_waypoints",
]  # fmt: skip

FRAME = "hexa_base"


@dataclass(frozen=True)
class Waypoint:
    """One pose of a path goal: position (m), quaternion (x, y, z, w), stamp (s, 0 = unset)."""

    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    stamp: float = 0.0
    frame_id: str = ""


def check_frame(frame_id: str) -> None:
    if frame_id not in ("", FRAME):
        raise ValueError(
            f"frame_id {frame_id!r} is not {FRAME!r} (or empty): there is no tf here, goals "
            f"must be given in {FRAME}"
        )


def braking_pose(start: Pose, twist: Any, limits: MotionLimits) -> Pose:
    """Where a constant deceleration at the platform limits from ``twist`` would come to rest."""
    v, w = (np.asarray(part, dtype=float) for part in twist)
    p = np.asarray(start.position) + v * (np.linalg.norm(v) / (2.0 * limits.linear_acceleration))
    rotvec = w * (np.linalg.norm(w) / (2.0 * limits.angular_acceleration))
    q = _qmul(_qexp(rotvec[None, :]), np.asarray(start.quaternion)[None, :])[0]  # base frame
    return Pose(tuple(p.tolist()), tuple(q.tolist()))


def check_reachable(g: Geometry, pose: Pose, angles: tuple[float, ...], what: str) -> None:
    """The goal pose itself first: its own error is clearer than one along the way."""
    try:
        inverse(g, pose, angles)
    except KinematicsError as exc:
        raise ValueError(f"{what} is unreachable: {exc}") from None


def plan_waypoints(
    kind: str,
    geometry: Geometry,
    limits: MotionLimits,
    dt: float,
    waypoints: Sequence[Waypoint] | Callable[[], Sequence[Waypoint]],
    frame_id: str,
    path_stamp: float,
    start: Pose,
    angles: tuple[float, ...],
    twist: Any,
    torque: TorqueCheck | None = None,
) -> Trajectory:
    """Check a path (``kind`` "path") or timed path ("trajectory") goal and plan it from the
    start state; ValueError names the pose and the rule. ``waypoints`` may be a function that
    returns them (decoded where this runs). ``torque``: check the drive torques
    (:func:`.torque_plans.torque_checked`; stretching scales the arrival times too)."""
    timed = kind == "trajectory"
    check_frame(frame_id)
    if callable(waypoints):
        waypoints = waypoints()
    if not waypoints:
        raise ValueError(f"the {kind} has no poses")
    targets: list[tuple[Pose, float | None]] = []
    for i, wp in enumerate(waypoints):
        check_frame(wp.frame_id)
        try:
            pose = Pose(wp.position, wp.orientation)
        except ValueError as exc:
            raise ValueError(f"{kind} pose {i}: {exc}") from None
        t = float(wp.stamp)
        if t == 0.0 and timed:
            raise ValueError(
                f"trajectory pose {i}: has no time (stamp 0); every pose of a trajectory "
                "needs its time (use /hexa/goal_path for as-fast-as-allowed waypoints)"
            )
        arrival = None if t == 0.0 else (t - path_stamp if path_stamp > 0.0 else t)
        if arrival is not None and not (math.isfinite(arrival) and arrival >= 0.0):
            raise ValueError(f"{kind} pose {i}: arrival time {arrival} s is in the past")
        targets.append((pose, arrival))
    for i, (pose, _) in enumerate(targets):
        check_reachable(geometry, pose, angles, f"{kind} pose {i}")
    planner: Callable[..., Trajectory] = plan_timed_path if timed else plan_path

    def plan(f: float) -> Trajectory:  # timed: every arrival is a float (checked above)
        lim = limits if f == 1.0 else limits.scaled(f)
        scaled = targets if f == 1.0 else [(p, None if t is None else t / f) for p, t in targets]
        return planner(geometry, start, scaled, lim, dt=dt, start_angles=angles, start_twist=twist)

    return torque_checked(torque, plan)


def plan_pose_goal(
    geometry: Geometry,
    limits: MotionLimits,
    dt: float,
    goal: Pose,
    start: Pose,
    angles: tuple[float, ...],
    twist: Any,
    scale: float = 1.0,
    min_duration: float = 0.0,
    torque: TorqueCheck | None = None,
) -> Trajectory:
    """Plan a pose goal from the start state: the limits scaled by ``scale``, stretched to take
    ``min_duration`` s at least, the torques checked when ``torque`` is given."""

    def plan_with(factor: float) -> Trajectory:
        lim = limits if factor == 1.0 else limits.scaled(factor)
        return plan_motion(geometry, start, goal, lim, dt=dt, start_angles=angles,
                           start_twist=twist)

    def plan(f: float) -> Trajectory:
        traj = plan_with(scale * f)
        if traj.duration < min_duration:
            traj = plan_with(scale * f * traj.duration / min_duration)
        return traj

    return torque_checked(torque, plan)


def plan_stop(
    model: DynamicsModel | TorqueCheck | None, *args: Any, **kwargs: Any
) -> Trajectory:
    """:func:`plan_motion` for a canceled goal's stop: with its efforts when ``model`` is given,
    never rejected for them (a stop must always be possible)."""
    traj = plan_motion(*args, **kwargs)
    if model is None:
        return traj
    return with_efforts(model.model if isinstance(model, TorqueCheck) else model, traj)
