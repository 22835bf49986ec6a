"""The demo scenario: what the platform is asked to do, as plain data (ROS-free).

The same scenario drives the real-time demo (``demo``: goals published on the suite's topics)
and the lockstep run that produces the golden bags (``lockstep``). Each :class:`Step` is one goal
on one of the IK node's goal topics and what must happen to it:

=========  ======================  ==========================================================
phase      goal topic              motion
=========  ======================  ==========================================================
home       /hexa/goal_pose         to the home pose
circle     /hexa/goal_trajectory   2 cm circle at 0.35 Hz, platform tilted 5° towards the
                                   direction of travel; two turns, amplitude fading in and out
tilt       /hexa/goal_path         roll +12°, -12°, pitch +12°, -12°, level (stops at each)
yaw        /hexa/goal_path         a full 360° yaw turn in four 90° waypoints (no stops)
reject     /hexa/goal_pose         50 cm above home: unreachable, must be REJECTED
back       /hexa/goal_pose         home again
=========  ======================  ==========================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hexa_kinematics import Geometry, quaternion_from_rpy

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True)
class Waypose:
    position: Vec3
    orientation: Quat
    t: float = 0.0  #: s after the goal is sent (0: as soon as the limits allow)


@dataclass(frozen=True)
class Step:
    phase: str
    kind: str  #: "pose", "path" or "trajectory"
    poses: tuple[Waypose, ...]
    expect: str = "reach"  #: "reach" or "reject"
    settle: float = 0.3  #: s to hold after the goal is reached (or rejected)

    @property
    def topic(self) -> str:
        return {
            "pose": "/hexa/goal_pose",
            "path": "/hexa/goal_path",
            "trajectory": "/hexa/goal_trajectory",
        }[self.kind]


LEVEL: Quat = (0.0, 0.0, 0.0, 1.0)


def _smoothstep(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


def circle_poses(
    z0: float,
    radius: float = 0.02,
    freq: float = 0.35,
    tilt: float = math.radians(5.0),
    turns: int = 2,
    step: float = 0.05,
) -> tuple[Waypose, ...]:
    """A circle around (0, 0, z0), amplitude fading in over the first turn and out over the
    last, sampled every ``step`` s (times from the goal)."""
    period = 1.0 / freq
    total = turns * period
    w = 2.0 * math.pi * freq
    out = []
    n = int(round(total / step))
    for k in range(1, n + 1):
        t = k * step
        env = _smoothstep(t / period) * _smoothstep((total - t) / period)
        roll, pitch = -env * tilt * math.sin(w * t), env * tilt * math.cos(w * t)
        out.append(
            Waypose(
                (env * radius * math.cos(w * t), env * radius * math.sin(w * t), z0),
                quaternion_from_rpy(roll, pitch, 0.0),
                t,
            )
        )
    return tuple(out)


def demo_scenario(geometry: Geometry | None = None) -> tuple[Step, ...]:
    g = geometry or Geometry.default()
    z0 = float(g.home_pose().position[2])
    home = Waypose((0.0, 0.0, z0), LEVEL)
    tilt = math.radians(12.0)
    sweep = tuple(
        Waypose((0.0, 0.0, z0), quaternion_from_rpy(r, p, 0.0))
        for r, p in ((tilt, 0.0), (-tilt, 0.0), (0.0, tilt), (0.0, -tilt), (0.0, 0.0))
    )
    yaw = tuple(
        Waypose((0.0, 0.0, z0), quaternion_from_rpy(0.0, 0.0, math.radians(a)))
        for a in (90.0, 180.0, 270.0, 360.0)
    )
    return (
        Step("home", "pose", (home,)),
        Step("circle", "trajectory", circle_poses(z0)),
        Step("tilt", "path", sweep),
        Step("yaw", "path", yaw),
        Step("reject", "pose", (Waypose((0.0, 0.0, z0 + 0.5), LEVEL),), expect="reject"),
        Step("back", "pose", (home,)),
    )
