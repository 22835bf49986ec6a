"""The bridge records every CAN frame it sends and receives into MCAP, read back independently."""

from __future__ import annotations

import os
import time
from pathlib import Path

import can
import rclpy
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from rosbags.highlevel import AnyReader

from hexa_hil_bridge import protocol as p
from hexa_hil_bridge.hil_bridge_node import HilBridgeNode
from hexa_hil_bridge.target_sim import TargetSim
from hexa_kinematics.geometry import Geometry, default_geometry_path
from hexa_recording.can_record import dbc_sha256
from hexa_recording.run_metadata import default_controller_config_path


def _bridge(ctx, ch: str, path: Path) -> HilBridgeNode:  # type: ignore[no-untyped-def]
    return HilBridgeNode(
        context=ctx,
        parameter_overrides=[
            Parameter("interface", value="virtual"),
            Parameter("channel", value=ch),
            Parameter("record", value=True),
            Parameter("record_path", value=str(path)),
        ],
    )


def test_recording_matches_the_bus(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "log"))
    ch = f"hexa_rec_{os.getpid()}"
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=20 + (os.getpid() + 79) % 80)
    target_bus = can.Bus(interface="virtual", channel=ch)
    sim = TargetSim(target_bus)
    node = _bridge(ctx, ch, tmp_path / "bags")
    try:
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        sim.start()
        time.sleep(1.0)
        sim.stop()
        time.sleep(0.1)
        stats = node.core.stats if node.core else None
        assert stats is not None
        node._teardown()  # stops the exchange (sends the final DISABLE) and closes the file
    finally:
        node.destroy_node()
        target_bus.shutdown()
        rclpy.try_shutdown(context=ctx)
    files = sorted((tmp_path / "bags").glob("*.mcap"))
    assert len(files) == 1
    counts = {"/hexa/can/rx": 0, "/hexa/can/tx": 0}
    ids: dict[str, set[int]] = {"/hexa/can/rx": set(), "/hexa/can/tx": set()}
    with AnyReader(files) as reader:  # an independent reader, strict about CDR sizes
        for conn, _t, raw in reader.messages():
            m = reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] += 1
            ids[conn.topic].add(m.id)
            assert m.is_rx == (conn.topic == "/hexa/can/rx") and m.dlc == len(m.data)
            assert m.header.frame_id == ch  # the CAN channel, as ROS 2 socketcan drivers do
    assert counts["/hexa/can/rx"] == stats.rx_frames == sim.frames_sent
    assert counts["/hexa/can/tx"] == stats.tx_frames
    assert ids["/hexa/can/rx"] == set(p.ID_FEEDBACK) | {p.ID_STATUS, p.ID_EFFORT}
    assert p.ID_HEARTBEAT in ids["/hexa/can/tx"]
    with open(files[0], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        decoded = [msg for _s, _c, _m, msg in reader.iter_decoded_messages()]
    assert meta["hexa"]["dbc_sha256"] == dbc_sha256(p.dbc_path())
    assert meta["hexa"]["protocol_version"] == str(p.PROTOCOL_VERSION)
    # geometry and gains: the installed defaults (no geometry_file / controller_config given)
    geometry = Geometry.from_yaml(default_geometry_path()).to_mapping()
    assert yaml.safe_load(meta["hexa"]["geometry"]) == geometry
    controller_yaml = default_controller_config_path()
    assert controller_yaml is not None
    assert meta["hexa"]["controller_config"] == controller_yaml.read_text()
    assert "kp:" in meta["hexa"]["controller_config"]
    assert len(decoded) == sum(counts.values())
    assert {d.header.frame_id for d in decoded} == {ch}
    fb = [d for d in decoded if d.id in p.ID_FEEDBACK]
    stamps = [d.header.stamp.sec + d.header.stamp.nanosec * 1e-9 for d in fb]
    assert stamps == sorted(stamps) and abs(stamps[-1] - time.time()) < 30


def test_unwritable_path_leaves_the_bridge_running(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "log"))
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=20 + (os.getpid() + 83) % 80)
    node = _bridge(ctx, f"hexa_rec_bad_{os.getpid()}", blocker / "bags")
    try:
        node.trigger_configure()
        assert node.core is not None and node.bus is not None  # configured, without recording
        assert node.recorder is None and "recording off" in node.recording_error
        node.trigger_activate()
        assert node.runner is not None and node.runner.running
    finally:
        node._teardown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
