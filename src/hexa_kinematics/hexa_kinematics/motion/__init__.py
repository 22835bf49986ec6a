"""Motion generation: time-parameterised, fully checked drive trajectories (ROS-free).

A motion goes from the current setpoint to a goal pose (:func:`plan_motion`) or through a list of
waypoints (:func:`plan_path`, for ``nav_msgs/Path`` goals). Each segment is a straight line in
position and a rotation about one fixed axis, timed by the minimum-jerk quintic and stretched
until every platform and drive limit holds; every sample is solved with the inverse kinematics
before anything is returned, and an infeasible one raises :class:`MotionError` saying where and
why. A preempting motion starts with the current setpoint's twist through a blend term.

The modules: ``limits`` (:class:`MotionLimits`, the error and the planner's constants),
``trajectory`` (:class:`Trajectory`), ``profiles`` (the time laws and quaternion helpers),
``segments`` (sampling one segment, the durations its limits allow), ``planner`` (the
stretching loop) and ``plan`` (the entry points). The geometric path, the time law, the checks
and the preemption blend are derived in docs/mechanism.md, "Motion generation".
"""

from __future__ import annotations

from .limits import LIMIT_TOLERANCE, MAX_SAMPLES, MAX_STRETCH, FloatArray, MotionError, MotionLimits
from .plan import plan_motion, plan_path
from .trajectory import Trajectory

__all__ = [
    "LIMIT_TOLERANCE",
    "MAX_SAMPLES",
    "MAX_STRETCH",
    "FloatArray",
    "MotionError",
    "MotionLimits",
    "Trajectory",
    "plan_motion",
    "plan_path",
]
