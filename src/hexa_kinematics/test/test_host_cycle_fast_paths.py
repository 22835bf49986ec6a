"""The host cycle's fast paths in hexa_kinematics give what the general paths give.

JointStateEncoder's one-``struct`` layouts against the reference concatenation; the
PoseStamped CDR of ik_service's platform pose against rclpy's message; GoalStream's row
conversions (``tolist``) against ``float()`` of each element.
"""

from __future__ import annotations

import math
import random
import struct

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.serialization import deserialize_message

from hexa_kinematics import JOINT_NAMES
from hexa_kinematics.goal_stream import FRAME, _hermite
from hexa_kinematics.ik_service_node import pose_stamped_cdr, pose_to_msg
from hexa_kinematics.pose import Pose
from hexa_runtime.joint_state_cdr import JointStateEncoder

_U32 = struct.Struct("<I")


def _reference_encode(
    enc: JointStateEncoder, stamp_ns: int, position: list[float], velocity: list[float],
    effort: list[float],
) -> bytes:  # fmt: skip
    """The encoder as it was: the parts one by one, padding as zero bytes."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    parts = [struct.pack("<4siI", b"\x00\x01\x00\x00", sec, nsec), enc._mid]
    r = enc._end
    for values in (position, velocity, effort):
        pad = -r % 4
        parts.append(b"\x00" * pad + _U32.pack(len(values)))
        r += pad + 4
        if values:
            pad = -r % 8
            parts.append(b"\x00" * pad + struct.pack(f"<{len(values)}d", *values))
            r += pad + 8 * len(values)
    return b"".join(parts)


@pytest.mark.parametrize(
    ("names", "frame_id"),
    [(JOINT_NAMES, ""), (JOINT_NAMES, "hexa_base"), (("a",), "xy"), ((), ""), (("ab", "c"), "f")],
)
def test_the_encoder_layouts_give_the_reference_bytes(
    names: tuple[str, ...], frame_id: str
) -> None:
    rng = random.Random(len(names) * 7 + len(frame_id))
    enc = JointStateEncoder(names, frame_id)
    for _ in range(200):
        arrays = [
            [rng.uniform(-10, 10) for _ in range(rng.choice([0, 1, 3, len(names)]))]
            for _ in range(3)
        ]
        stamp = rng.randrange(-(2**60), 2**60)
        assert enc.encode(stamp, *arrays) == _reference_encode(enc, stamp, *arrays)
    assert enc.encode(5, np.arange(6.0), (1, 2, 3, 4, 5, 6)) == _reference_encode(
        enc, 5, list(np.arange(6.0)), [1, 2, 3, 4, 5, 6], []
    )


def test_the_platform_pose_cdr_is_the_pose_stamped_message() -> None:
    rng = random.Random(3)
    for _ in range(200):
        q = [rng.uniform(-1, 1) for _ in range(4)]
        n = math.sqrt(sum(v * v for v in q))
        pose = Pose((rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0, 1)),
                    (q[0] / n, q[1] / n, q[2] / n, q[3] / n))  # fmt: skip
        sec, nsec = rng.randrange(2**31), rng.randrange(10**9)
        want = PoseStamped()
        want.header.stamp.sec, want.header.stamp.nanosec = sec, nsec
        want.header.frame_id = FRAME
        want.pose = pose_to_msg(pose)
        assert deserialize_message(pose_stamped_cdr(sec, nsec, pose), PoseStamped) == want


def test_hermite_on_rows_equals_the_per_element_formula() -> None:
    rng = np.random.default_rng(1)
    for _ in range(100):
        q0, v0, q1, v1 = (rng.uniform(-3, 3, 6) for _ in range(4))
        s, dt = float(rng.uniform(0, 1)), 0.002
        angles, rates = _hermite(q0, v0, q1, v1, s, dt)
        s2, s3 = s * s, s * s * s
        h00, h01 = 2 * s3 - 3 * s2 + 1, 3 * s2 - 2 * s3
        h10, h11 = (s3 - 2 * s2 + s) * dt, (s3 - s2) * dt
        want_a = tuple(
            float(h00 * float(a) + h10 * float(b) + h01 * float(c) + h11 * float(d))
            for a, b, c, d in zip(q0, v0, q1, v1, strict=True)
        )
        want_r = tuple(
            float(float(b) + s * (float(d) - float(b))) for b, d in zip(v0, v1, strict=True)
        )
        assert angles == want_a and rates == want_r
        assert all(type(v) is float for v in angles + rates)
