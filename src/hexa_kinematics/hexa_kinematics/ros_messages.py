"""ROS message conversions of ik_service: Pose <-> geometry_msgs, PoseStamped as CDR bytes
(the 500 Hz /hexa/platform_pose without rclpy's message conversion), and the RViz markers."""

from __future__ import annotations

import math
import struct
from typing import Any

import numpy as np
from geometry_msgs.msg import Point
from geometry_msgs.msg import Pose as PoseMsg
from visualization_msgs.msg import Marker, MarkerArray

from .geometry import Geometry
from .goal_stream import FRAME
from .pose import Pose

__all__ = ["markers", "pose_from_msg", "pose_stamped_cdr", "pose_to_msg"]


def pose_from_msg(msg: PoseMsg) -> Pose:
    """Validated :class:`Pose` from a geometry_msgs/Pose (ValueError with the reason if bad)."""
    p, o = msg.position, msg.orientation
    return Pose((p.x, p.y, p.z), (o.x, o.y, o.z, o.w))


def pose_to_msg(pose: Pose) -> PoseMsg:
    m = PoseMsg()
    m.position.x, m.position.y, m.position.z = (float(v) for v in pose.position)
    q = pose.quaternion
    m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = (float(v) for v in q)
    return m


_FRAME_CDR = FRAME.encode() + b"\x00"
#: PoseStamped in plain little-endian CDR, frame_id FRAME: encapsulation, stamp (sec, nanosec),
#: frame_id (length, bytes), padding to 8, position xyz, orientation xyzw
_POSE_STAMPED = struct.Struct(f"<4siII{len(_FRAME_CDR)}s{-(12 + len(_FRAME_CDR)) % 8}x7d")
_STAMP = struct.Struct("<iI")


def pose_stamped_cdr(sec: int, nanosec: int, pose: Pose) -> bytes:
    """CDR bytes of a geometry_msgs/PoseStamped in ``hexa_base`` (what publishing the message
    built by :func:`pose_to_msg` sends, without rclpy's message conversion)."""
    p, q = pose.position, pose.quaternion
    return _POSE_STAMPED.pack(
        b"\x00\x01\x00\x00", sec, nanosec, len(_FRAME_CDR), _FRAME_CDR,
        float(p[0]), float(p[1]), float(p[2]),
        float(q[0]), float(q[1]), float(q[2]), float(q[3]),
    )  # fmt: skip


def markers(g: Geometry, pose: Pose, angles: list[float], stamp: Any) -> MarkerArray:
    """Ring, carriages, rods and platform in ``hexa_base`` (RViz / Foxglove, no configuration)."""
    R = g.ring_radius
    m = np.array(pose.rotation_matrix())
    p = np.array(pose.position)
    verts = [p + m @ np.array([cx, cy, 0.0]) for cx, cy in g.vertices_local]
    carts = [np.array([R * math.cos(a), R * math.sin(a), 0.0]) for a in angles]

    def marker(
        mid: int, kind: int, rgba: tuple[float, float, float, float], scale: float
    ) -> Marker:
        mk = Marker()
        mk.header.frame_id = FRAME
        mk.header.stamp = stamp
        mk.ns = "hexa"
        mk.id = mid
        mk.type = kind
        mk.action = Marker.ADD
        mk.pose.orientation.w = 1.0
        mk.scale.x = mk.scale.y = mk.scale.z = scale
        mk.color.r, mk.color.g, mk.color.b, mk.color.a = rgba
        return mk

    def pt(v: np.ndarray) -> Point:
        return Point(x=float(v[0]), y=float(v[1]), z=float(v[2]))

    ring = marker(0, Marker.LINE_STRIP, (0.6, 0.6, 0.6, 1.0), 0.004)
    ring.points = [
        pt(np.array([R * math.cos(t), R * math.sin(t), 0.0]))
        for t in np.linspace(0, 2 * math.pi, 121)
    ]
    cart = marker(1, Marker.CUBE_LIST, (0.9, 0.5, 0.1, 1.0), 0.02)
    cart.points = [pt(c) for c in carts]
    rods = marker(2, Marker.LINE_LIST, (0.2, 0.4, 0.9, 1.0), 0.004)
    rods.points = [pt(x) for i in range(6) for x in (carts[i], verts[i // 2])]
    plat = marker(3, Marker.TRIANGLE_LIST, (0.1, 0.7, 0.3, 0.8), 1.0)
    plat.points = [pt(v) for v in verts]
    return MarkerArray(markers=[ring, cart, rods, plat])
