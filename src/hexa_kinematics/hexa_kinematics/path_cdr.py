"""nav_msgs/Path from its CDR bytes, without rclpy (ROS-free; the goal topics' fast path).

rclpy's ``deserialize_message`` builds a Python object per nested message: 0.5 s for a
10,000-pose path here, on the thread that takes the goals and with the GIL held, so the other
goals queued up behind it and the 500 Hz setpoint stream missed ticks. The layout is fixed
(plain little-endian CDR, XCDR1): a header (stamp, frame_id), then the poses, each a
PoseStamped (header, position xyz, orientation xyzw as float64, aligned to 8 from the start of
the payload); :func:`decode_path` walks it with ``struct`` (about 1 µs a pose).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any

from .errors import KinematicsError

__all__ = [
    "PathCdrError",
    "PathPose",
    "decode_path",
    "decode_waypoints",
    "path_header",
    "path_pose_count",
]

_ENCAPSULATION = b"\x00\x01"  # CDR_LE
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_POSE = struct.Struct("<7d")


class PathCdrError(KinematicsError):
    """The bytes are not a little-endian CDR nav_msgs/Path (too short, bad lengths)."""


@dataclass(frozen=True)
class PathPose:
    """One pose of a path: its header and its pose (metres, quaternion x, y, z, w)."""

    sec: int
    nanosec: int
    frame_id: str
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]


def _header(buf: bytes, off: int) -> tuple[int, int, str, int]:
    """(sec, nanosec, frame_id, offset after it) of a std_msgs/Header at payload offset off."""
    off += -off % 4
    sec, nsec = _STAMP.unpack_from(buf, 4 + off)
    off += 8
    (n,) = _U32.unpack_from(buf, 4 + off)
    off += 4
    if n == 0 or 4 + off + n > len(buf):
        raise PathCdrError(f"frame_id of {n} bytes at offset {off} does not fit")
    frame = buf[4 + off : 4 + off + n - 1].decode("utf-8", errors="replace")
    return sec, nsec, frame, off + n


def path_header(buf: bytes) -> tuple[int, int, str]:
    """``(sec, nanosec, frame_id)`` of a serialized Path's header."""
    try:
        if buf[:2] != _ENCAPSULATION:
            raise PathCdrError("not little-endian CDR (encapsulation 00 01)")
        sec, nsec, frame, _ = _header(buf, 0)
    except struct.error as exc:
        raise PathCdrError(f"a Path is longer than {len(buf)} bytes: {exc}") from None
    return sec, nsec, frame


def path_pose_count(buf: bytes) -> int:
    """The number of poses in a serialized Path, read from its bytes without decoding them."""
    try:
        if buf[:2] != _ENCAPSULATION:
            raise PathCdrError("not little-endian CDR (encapsulation 00 01)")
        off = _header(buf, 0)[3]
        off += -off % 4
        return int(_U32.unpack_from(buf, 4 + off)[0])
    except struct.error as exc:
        raise PathCdrError(f"a Path is longer than {len(buf)} bytes: {exc}") from None


def decode_path(buf: bytes) -> tuple[tuple[int, int, str], list[PathPose]]:
    """``((sec, nanosec, frame_id), poses)`` of a serialized nav_msgs/Path.

    :raises PathCdrError: the bytes are not a little-endian CDR Path.
    """
    try:
        if buf[:2] != _ENCAPSULATION:
            raise PathCdrError("not little-endian CDR (encapsulation 00 01)")
        sec, nsec, frame, off = _header(buf, 0)
        off += -off % 4
        (count,) = _U32.unpack_from(buf, 4 + off)
        off += 4
        if count * 64 > len(buf):  # each pose takes at least 64 bytes
            raise PathCdrError(f"{count} poses cannot fit in {len(buf)} bytes")
        poses = []
        unpack_pose = _POSE.unpack_from
        for _ in range(count):
            psec, pnsec, pframe, off = _header(buf, off)
            off += -off % 8
            x, y, z, qx, qy, qz, qw = unpack_pose(buf, 4 + off)
            off += 56
            poses.append(PathPose(psec, pnsec, pframe, (x, y, z), (qx, qy, qz, qw)))
    except struct.error as exc:
        raise PathCdrError(f"a Path is longer than {len(buf)} bytes: {exc}") from None
    return (sec, nsec, frame), poses


def decode_waypoints(buf: bytes) -> list[Any]:
    """The poses of a serialized Path as :class:`~hexa_kinematics.goal_stream.Waypoint` objects
    (stamps in s): picklable as ``functools.partial(decode_waypoints, buf)``, so that a planner
    worker process decodes them."""
    from .goal_stream import Waypoint

    return [
        Waypoint(p.position, p.orientation, p.sec + p.nanosec * 1e-9, p.frame_id)
        for p in decode_path(buf)[1]
    ]
