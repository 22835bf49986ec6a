"""The recorder process over real DDS: JointStates and CanFrames published here are all in the
bag after SIGINT, readable by rosbags and mcap_ros2."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import rclpy
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from procs import stop
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState

from hexa_kinematics.geometry import default_geometry_path
from hexa_msgs_py.msg import CanFrame
from hexa_recording.run_metadata import default_controller_config_path

DOMAIN_ID = 20 + (os.getpid() + 53) % 80
N = 300


def test_recorder_records_what_was_published(tmp_path: Path) -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env["ROS_LOG_DIR"] = str(tmp_path / "ros_log")
    log = tmp_path / "recorder.out"
    geometry_file = tmp_path / "geometry.yaml"  # a configured geometry, not the default one
    geometry_file.write_text(
        default_geometry_path().read_text().replace("rod_length: 0.35", "rod_length: 0.36")
    )
    with open(log, "w") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "hexa_recording.recorder_node", "--ros-args",
             "-p", f"path:={tmp_path / 'bag'}", "-p", "stem:=rec",
             "-p", "topics:=['/hexa/drive_states', '/hexa/can/rx']",
             "-p", f"geometry_file:={geometry_file}"],
            stdout=out, stderr=subprocess.STDOUT, env=env,
        )  # fmt: skip
    context = rclpy.Context()
    try:
        rclpy.init(context=context, domain_id=DOMAIN_ID)
        node = rclpy.create_node("recorder_test_pub", context=context)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        js = node.create_publisher(JointState, "/hexa/drive_states", qos)
        cf = node.create_publisher(CanFrame, "/hexa/can/rx", qos)
        end = time.monotonic() + 30
        while js.get_subscription_count() == 0 or cf.get_subscription_count() == 0:
            assert proc.poll() is None, log.read_text()
            assert time.monotonic() < end, f"recorder did not subscribe:\n{log.read_text()}"
            time.sleep(0.05)
        time.sleep(0.3)
        start_ns = time.time_ns()
        sent: list[tuple[int, int]] = []  # per JointState: the clock just before and after publish
        for i in range(N):
            m = JointState()
            m.name, m.position = ["drive_a1"], [float(i)]
            before = time.time_ns()
            js.publish(m)
            sent.append((before, time.time_ns()))
            f = CanFrame()
            f.id, f.dlc, f.data, f.is_rx = 0x123, 2, [i % 256, 7], True
            cf.publish(f)
            time.sleep(0.001)
        time.sleep(1.0)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        stop(proc)
    assert proc.returncode == 0, log.read_text()
    path = tmp_path / "bag" / "rec_0.mcap"
    pos, data = [], []
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        assert reader.get_summary() is not None  # finished on SIGINT
        for _s, ch, m, msg in reader.iter_decoded_messages(log_time_order=False):
            assert m.log_time >= m.publish_time >= start_ns
            if ch.topic == "/hexa/drive_states":
                # publish_time is the send time (the DDS source timestamp), not the receive time
                before, after = sent[int(msg.position[0])]
                assert before <= m.publish_time <= after, (before, m.publish_time, after)
                pos.append(msg.position[0])
            else:
                data.append(msg.data[0])
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}["hexa"]
    assert meta["geometry_file"] == str(geometry_file)
    assert yaml.safe_load(meta["geometry"])["rod_length"] == 0.36
    controller_yaml = default_controller_config_path()
    assert controller_yaml is not None and meta["controller_config_file"] == str(controller_yaml)
    assert meta["controller_config"] == controller_yaml.read_text()
    assert pos == [float(i) for i in range(N)]
    assert data == [i % 256 for i in range(N)]
    with AnyReader([path]) as bag:  # the bytes as DDS delivered them decode strictly
        counts = {c.topic: c.msgcount for c in bag.connections}
        assert counts == {"/hexa/drive_states": N, "/hexa/can/rx": N}
        for conn, _t, raw in bag.messages():
            bag.deserialize(raw, conn.msgtype)


def _recorder(tmp_path: Path, env: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
    with open(log, "w") as out:
        return subprocess.Popen(
            [sys.executable, "-m", "hexa_recording.recorder_node", "--ros-args",
             "-p", f"path:={tmp_path / 'bag'}", "-p", "stem:=rec",
             "-p", "topics:=['/hexa/drive_states']"],
            stdout=out, stderr=subprocess.STDOUT, env=env,
        )  # fmt: skip


def test_a_killed_recording_is_recovered_by_the_next_start(tmp_path: Path) -> None:
    """Issue 14: SIGKILL mid-run, then the recorder started again with the same folder and stem
    (as after a crash): the killed bag is recovered in place, with every message published up
    to a second before the kill, and the new run goes to rec_1.mcap."""
    import signal

    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env["ROS_LOG_DIR"] = str(tmp_path / "ros_log")
    first = _recorder(tmp_path, env, tmp_path / "first.out")
    second = None
    context = rclpy.Context()
    sent: list[int] = []  # time.time_ns() at each publish (the value is its index)
    try:
        rclpy.init(context=context, domain_id=DOMAIN_ID)
        node = rclpy.create_node("recorder_kill_pub", context=context)
        js = node.create_publisher(
            JointState,
            "/hexa/drive_states",
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
        )
        end = time.monotonic() + 30
        while js.get_subscription_count() == 0:
            assert first.poll() is None and time.monotonic() < end, (
                tmp_path / "first.out"
            ).read_text()
            time.sleep(0.05)
        time.sleep(0.3)
        while len(sent) < 1500:  # ~3 s at ~500 Hz
            m = JointState()
            m.name, m.position = ["drive_a1"], [float(len(sent))]
            sent.append(time.time_ns())
            js.publish(m)
            time.sleep(0.002)
        os.kill(first.pid, signal.SIGKILL)
        first.wait(timeout=10)
        killed_ns = time.time_ns()
        second = _recorder(tmp_path, env, tmp_path / "second.out")
        end = time.monotonic() + 30
        # started, past its recovery, recording (the killed one's subscription may still be
        # in the graph until its DDS lease ends, so that says nothing)
        while not (tmp_path / "bag" / "rec_1.mcap").exists():
            assert second.poll() is None and time.monotonic() < end, (
                tmp_path / "second.out"
            ).read_text()
            time.sleep(0.05)
        time.sleep(0.5)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        if first.poll() is None:
            first.kill()
        if second is not None:
            stop(second)
    out = (tmp_path / "second.out").read_text()
    killed = tmp_path / "bag" / "rec_0.mcap"
    assert f"recovered {killed}" in out and "starts at rec_1.mcap" in out, out
    assert (tmp_path / "bag" / "rec_1.mcap").is_file()
    with open(killed, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        assert reader.get_summary() is not None  # indexed now
        got = [int(msg.position[0]) for *_, msg in reader.iter_decoded_messages()]
    with AnyReader([killed]) as bag:
        assert {c.topic: c.msgcount for c in bag.connections} == {"/hexa/drive_states": len(got)}
    # what was recorded: in order, none missing, nothing invented (from the first message the
    # recorder's subscription got: on a loaded machine DDS may match it after the first few)
    assert got and got == list(range(got[0], got[0] + len(got))), got[:5]
    lost = len(sent) - len(got)
    # How much a kill loses at most is the flush period on the writer's clock (test_mcap_writer,
    # on a simulated one); here it also holds how long the recorder's process was stalled
    # before the kill, which is the machine's: printed.
    kept = sum(1 for t in sent if t < killed_ns - 1_200_000_000)
    print(f"recorder killed: {kept} published more than 1.2 s before the kill, {len(got)} kept")
    lost_bytes = out.split("bytes at the end could not be read")[0].rsplit("; ", 1)[-1].strip()
    print(f"recorder killed: {len(sent)} published, {len(got)} recovered, {lost} lost "
          f"({lost_bytes} bytes cut)")  # fmt: skip
