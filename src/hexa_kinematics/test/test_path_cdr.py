"""The Path CDR decoder reads what rclpy serializes, field for field (the oracle: rclpy)."""

from __future__ import annotations

import random

import pytest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.serialization import serialize_message

from hexa_kinematics.path_cdr import PathCdrError, decode_path, path_header, path_pose_count


def _path(rng: random.Random, n: int) -> Path:
    msg = Path()
    msg.header.frame_id = "f" * rng.randrange(0, 9)  # every alignment of what follows
    msg.header.stamp.sec, msg.header.stamp.nanosec = (
        rng.randrange(-5, 1 << 30),
        rng.randrange(1 << 30),
    )
    for _ in range(n):
        ps = PoseStamped()
        ps.header.frame_id = rng.choice(["", "hexa_base", "a", "abc", "map_frame"])
        ps.header.stamp.sec, ps.header.stamp.nanosec = rng.randrange(1 << 20), rng.randrange(10**9)
        p, o = ps.pose.position, ps.pose.orientation
        p.x, p.y, p.z = (rng.uniform(-1, 1) for _ in range(3))
        o.x, o.y, o.z, o.w = (rng.uniform(-1, 1) for _ in range(4))
        msg.poses.append(ps)
    return msg


def test_decode_equals_the_message() -> None:
    rng = random.Random(14)
    for n in (0, 1, 2, 3, 7, 50):
        for _ in range(10):
            msg = _path(rng, n)
            data = serialize_message(msg)
            (sec, nsec, frame), poses = decode_path(data)
            assert (sec, nsec, frame) == path_header(data)
            assert (sec, nsec, frame) == (msg.header.stamp.sec, msg.header.stamp.nanosec,
                                          msg.header.frame_id)  # fmt: skip
            assert path_pose_count(data) == n == len(poses)
            for got, ps in zip(poses, msg.poses, strict=True):
                p, o = ps.pose.position, ps.pose.orientation
                assert (got.sec, got.nanosec, got.frame_id) == (
                    ps.header.stamp.sec, ps.header.stamp.nanosec, ps.header.frame_id
                )  # fmt: skip
                assert got.position == (p.x, p.y, p.z)
                assert got.orientation == (o.x, o.y, o.z, o.w)


def test_bad_bytes_are_a_path_cdr_error() -> None:
    data = serialize_message(_path(random.Random(1), 5))
    for bad in (
        b"",
        b"\x00\x00\x00\x00",
        data[:20],
        data[:-30],
        b"\x00\x01\x00\x00" + b"\xff" * 40,
    ):
        with pytest.raises(PathCdrError):
            decode_path(bad)
    with pytest.raises(PathCdrError, match="encapsulation"):
        path_pose_count(b"\x01\x00" + data[2:])
