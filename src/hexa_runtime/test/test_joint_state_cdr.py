"""JointStateEncoder: what rclpy and rosbags read back is the message that was meant."""

from __future__ import annotations

import math

import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from hexa_runtime.joint_state_cdr import JointStateDecoder, JointStateEncoder
from hexa_runtime.joints import JOINT_NAMES


@pytest.mark.parametrize(
    ("pos", "vel", "eff"),
    [
        ([0.1, -2.0, 3.5, 1e-9, -7.25, 6.0], [0.5] * 6, []),  # setpoints
        ([1.0] * 6, [2.0] * 6, [3.0] * 6),  # drive states
        ([], [], [0.25, -0.5, 9.0, -9.0, 0.0, math.pi]),  # commands
        ([], [], []),
    ],
)
@pytest.mark.parametrize("frame_id", ["", "hexa_base"])
def test_rclpy_and_rosbags_read_back_the_message(pos, vel, eff, frame_id) -> None:  # type: ignore[no-untyped-def]
    enc = JointStateEncoder(JOINT_NAMES, frame_id)
    stamp = 1_797_285_424_122_786_804
    data = enc.encode(stamp, pos, vel, eff)
    m = deserialize_message(data, JointState)
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == divmod(stamp, 10**9)
    assert m.header.frame_id == frame_id and list(m.name) == list(JOINT_NAMES)
    assert list(m.position) == pos and list(m.velocity) == vel and list(m.effort) == eff
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    r = ts.deserialize_cdr(data, "sensor_msgs/msg/JointState")  # strict: no trailing bytes
    assert list(r.position) == pos and list(r.effort) == eff and r.header.frame_id == frame_id
    assert list(r.name) == list(JOINT_NAMES)


@pytest.mark.parametrize("vel", [[0.5, -0.25, 1.0, 2.0, -3.0, 4.0], []])
def test_the_decoder_reads_back_what_the_encoder_wrote(vel) -> None:  # type: ignore[no-untyped-def]
    """One layout, one module: the controller's fast path reads the bridge's drive states."""
    pos = [0.1, -2.0, 3.5, 1e-9, -7.25, 6.0]
    data = JointStateEncoder(JOINT_NAMES, "hexa_base").encode(1, pos, vel, [1.0] * 6)
    assert JointStateDecoder(JOINT_NAMES).decode(data) == (pos, vel or None)
    assert JointStateDecoder(tuple(reversed(JOINT_NAMES))).decode(data) is None  # other order
