"""CDR bytes of the suite's messages without rclpy (rosbags' typestore), and their decoding.

rclpy's ``serialize_message`` in the PyPI wheels can append stray bytes that strict readers
(rosbags) reject, so bags written outside a node use these encoders; they produce exactly the
bytes of the message definition.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hexa_hil_bridge.bridge_core import JOINT_NAMES
from hexa_recording.bag_read import typestore  # one typestore: the reader registers into it


def _types() -> Any:
    return typestore().types


def _header(t: float, frame_id: str = "") -> Any:
    T = _types()
    sec, nsec = divmod(int(round(t * 1e9)), 1_000_000_000)
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame_id
    )


def _ser(msg: Any, type_name: str) -> bytes:
    return bytes(typestore().serialize_cdr(msg, type_name))


def joint_state(
    t: float,
    position: Sequence[float],
    velocity: Sequence[float] = (),
    effort: Sequence[float] = (),
) -> bytes:
    T = _types()
    m = T["sensor_msgs/msg/JointState"](
        header=_header(t),
        name=list(JOINT_NAMES),
        position=np.asarray(position, dtype=np.float64),
        velocity=np.asarray(velocity, dtype=np.float64),
        effort=np.asarray(effort, dtype=np.float64),
    )
    return _ser(m, "sensor_msgs/msg/JointState")


def _pose(position: Sequence[float], orientation: Sequence[float]) -> Any:
    T = _types()
    x, y, z = (float(v) for v in position)
    qx, qy, qz, qw = (float(v) for v in orientation)
    return T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=x, y=y, z=z),
        orientation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
    )


def pose_stamped(t: float, position: Sequence[float], orientation: Sequence[float]) -> bytes:
    T = _types()
    m = T["geometry_msgs/msg/PoseStamped"](
        header=_header(t, "hexa_base"), pose=_pose(position, orientation)
    )
    return _ser(m, "geometry_msgs/msg/PoseStamped")


def path(poses: Sequence[tuple[float, Sequence[float], Sequence[float]]], t: float = 0.0) -> bytes:
    """nav_msgs/Path; ``poses`` = [(stamp s, position, quaternion)], header stamp ``t``."""
    T = _types()
    m = T["nav_msgs/msg/Path"](
        header=_header(t, "hexa_base"),
        poses=[
            T["geometry_msgs/msg/PoseStamped"](header=_header(ts, "hexa_base"), pose=_pose(p, q))
            for ts, p, q in poses
        ],
    )
    return _ser(m, "nav_msgs/msg/Path")


def goal_status(goal_id: str, status: int, text: str, t: float = 0.0) -> bytes:
    T = _types()
    sec, nsec = divmod(int(round(t * 1e9)), 1_000_000_000)
    m = T["actionlib_msgs/msg/GoalStatus"](
        goal_id=T["actionlib_msgs/msg/GoalID"](
            stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), id=goal_id
        ),
        status=int(status),
        text=text,
    )
    return _ser(m, "actionlib_msgs/msg/GoalStatus")


def string(text: str) -> bytes:
    return _ser(_types()["std_msgs/msg/String"](data=text), "std_msgs/msg/String")
