"""The rosbag2-compatible MCAP writer: read back with rosbags and mcap_ros2, rotation, crash
safety (SIGKILL), failures (unwritable path, full disk)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState

from hexa_msgs_py.msg import CanFrame
from hexa_recording.bag_recover import RecoverError, is_unfinished, recover, recover_unfinished
from hexa_recording.mcap_writer import SEPARATOR, McapBagWriter, RecorderError

N = 300
T0 = 1_700_000_000_000_000_000


def joint_state(i: int) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = 100 + i, 7
    m.name = [f"drive_{k}" for k in range(6)]
    m.position = [i + 0.5 * k for k in range(6)]
    return m


def can_frame(i: int) -> CanFrame:
    m = CanFrame()
    m.header.frame_id = "vcan0"
    m.id, m.is_rx, m.dlc, m.data = 0x100 + i % 7, bool(i % 2), 3, [i % 256, 1, 2]
    return m


def diag(i: int) -> DiagnosticArray:
    m = DiagnosticArray()
    s = DiagnosticStatus(name="hexa/x", message=f"m{i}", level=DiagnosticStatus.WARN)
    s.values = [KeyValue(key="k", value=str(i))]
    m.status = [s]
    return m


TOPICS = {
    "/hexa/drive_states": ("sensor_msgs/msg/JointState", joint_state),
    "/hexa/can/rx": ("hexa_msgs_py/msg/CanFrame", can_frame),
    "/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", diag),
}


def write_bag(directory: Path, **kw) -> McapBagWriter:  # type: ignore[no-untyped-def]
    w = McapBagWriter(directory, "t", run_metadata={"dbc_hash": "abc", "kp": "160"}, **kw)
    for topic, (type_name, _) in TOPICS.items():
        w.add_topic(topic, type_name)
    for i in range(N):
        for j, (topic, (_, make)) in enumerate(TOPICS.items()):
            t = T0 + i * 1_000_000 + j
            w.write(topic, serialize_message(make(i)), t + 500, t)
    w.close()
    return w


def check_values(topic: str, i: int, msg) -> None:  # type: ignore[no-untyped-def]
    if topic == "/hexa/drive_states":
        assert list(msg.position) == [i + 0.5 * k for k in range(6)]
        assert msg.header.stamp.sec == 100 + i and len(msg.name) == 6
    elif topic == "/hexa/can/rx":
        assert msg.id == 0x100 + i % 7 and msg.is_rx == bool(i % 2)
        assert list(msg.data) == [i % 256, 1, 2] and msg.header.frame_id == "vcan0"
    else:
        assert msg.status[0].message == f"m{i}" and msg.status[0].values[0].value == str(i)


def rosbags_deserialize(reader: AnyReader, raw: bytes, msgtype: str):  # type: ignore[no-untyped-def]
    """rclpy's serialize_message (Jazzy wheels) returns up to 8 bytes past the CDR data, which
    rosbags rejects ("CDR message size mismatch"): retry without that tail."""
    for cut in (0, 4, 8):
        try:
            return reader.deserialize(raw[: len(raw) - cut], msgtype)
        except Exception:
            if cut == 8:
                raise
    return None


def read_rosbags(files: list[Path]) -> dict[str, int]:
    counts: dict[str, int] = {t: 0 for t in TOPICS}
    with AnyReader(files) as reader:
        for conn, _t, raw in reader.messages():
            msg = rosbags_deserialize(reader, raw, conn.msgtype)
            check_values(conn.topic, counts[conn.topic], msg)
            counts[conn.topic] += 1
    return counts


def read_mcap_ros2(path: Path) -> dict[str, int]:
    counts: dict[str, int] = {t: 0 for t in TOPICS}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, ch, m, msg in reader.iter_decoded_messages(log_time_order=False):
            check_values(ch.topic, counts[ch.topic], msg)
            assert m.log_time == m.publish_time + 500
            counts[ch.topic] += 1
    return counts


def test_round_trip_rosbags_and_mcap_ros2(tmp_path: Path) -> None:
    w = write_bag(tmp_path)
    assert w.files == [tmp_path / "t_0.mcap"] and not w.failed
    assert read_rosbags(w.files) == {t: N for t in TOPICS}
    assert read_mcap_ros2(w.files[0]) == {t: N for t in TOPICS}
    with open(w.files[0], "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr" and "offered_qos_profiles" in ch.metadata
            assert "reliability: reliable" in ch.metadata["offered_qos_profiles"]
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {t for t, _ in TOPICS.values()}
        assert all(s.encoding == "ros2msg" for s in schemas.values())
        can_text = schemas["hexa_msgs_py/msg/CanFrame"].data.decode()
        assert f"\n{SEPARATOR}\nMSG: std_msgs/Header\n" in can_text
        assert f"\n{SEPARATOR}\nMSG: builtin_interfaces/Time\n" in can_text
        assert can_text.startswith("# One raw CAN frame")  # comments kept
        diag_text = schemas["diagnostic_msgs/msg/DiagnosticArray"].data.decode()
        assert diag_text.count(SEPARATOR) == 4  # Header, Time, DiagnosticStatus, KeyValue
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert meta["hexa"] == {"dbc_hash": "abc", "kp": "160"}
        assert meta["rosbag2"]["serialization_format"] == "cdr"
        assert "message_count: 900" in meta["rosbag2"]["serialized_metadata"]


def test_rotation_by_size_and_duration(tmp_path: Path) -> None:
    w = write_bag(tmp_path / "size", max_bytes=6_000)
    assert len(w.files) >= 3, w.files
    assert read_rosbags(w.files) == {t: N for t in TOPICS}
    total = {t: 0 for t in TOPICS}
    for f in w.files:
        with open(f, "rb") as fh:  # every split is a complete file with its own summary
            assert make_reader(fh).get_summary() is not None
        for _s, ch, _m in make_reader(open(f, "rb")).iter_messages():  # noqa: SIM115
            total[ch.topic] += 1
    assert total == {t: N for t in TOPICS}
    clock = iter(range(10**6))
    w2 = McapBagWriter(tmp_path / "dur", "t", max_seconds=100, clock=lambda: float(next(clock)))
    w2.add_topic("/hexa/drive_states", "sensor_msgs/msg/JointState")
    for i in range(250):  # the clock advances ≥ 1 s per call: a split every ≤ 100 writes
        w2.write("/hexa/drive_states", serialize_message(joint_state(i)), T0 + i)
    w2.close()
    assert len(w2.files) >= 3 and [f.name for f in w2.files[:2]] == ["t_0.mcap", "t_1.mcap"]
    with AnyReader(w2.files) as r:
        assert sum(1 for _ in r.messages()) == 250


WRITER_SCRIPT = textwrap.dedent(
    """
    import sys, time
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from hexa_recording.mcap_writer import McapBagWriter
    w = McapBagWriter(sys.argv[1], "crash", flush_period_s=0.2)
    w.add_topic("/hexa/drive_states", "sensor_msgs/msg/JointState")
    i = 0
    while True:
        m = JointState(); m.position = [float(i)]
        w.write("/hexa/drive_states", serialize_message(m), time.time_ns())
        i += 1
        if i % 100 == 0:
            print(i, time.time_ns(), flush=True)
        time.sleep(0.0002)
    """
)


class StepClock:
    """A monotonic clock (s) that moves only when told."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _readable(path: Path) -> list[float]:
    """What a streaming reader gets of the file as it is on disk now (a SIGKILL now)."""
    values: list[float] = []
    with open(path, "rb") as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        try:
            for *_, msg in reader.iter_decoded_messages(log_time_order=False):
                values.append(msg.position[0])
        except McapError:  # the unfinished tail
            pass
    return values


@pytest.mark.parametrize("period", [0.2, 1.0])
def test_a_kill_at_any_moment_loses_at_most_the_flush_period(
    tmp_path: Path, period: float
) -> None:
    """The promise of crash safety, on the writer's own clock: at every moment, everything
    written more than ``flush_period_s`` ago is on disk and reads back, in order. (The live
    SIGKILL below shows the wiring: a real kill, recovery, the next file.)"""
    clock = StepClock()
    w = McapBagWriter(tmp_path, "cut", flush_period_s=period, clock=clock)
    w.add_topic("/hexa/drive_states", "sensor_msgs/msg/JointState")
    written: list[float] = []  # the clock at each write
    for i in range(1500):  # 3 s, a message every 2 ms
        m = JointState()
        m.position = [float(i)]
        w.write("/hexa/drive_states", serialize_message(m), T0 + i)
        written.append(clock.t)
        if i % 37 == 0:  # a kill now: what is on disk?
            on_disk = _readable(w.current_file)  # type: ignore[arg-type]
            assert on_disk == [float(k) for k in range(len(on_disk))]
            must = sum(1 for t in written if t <= clock.t - period)
            assert len(on_disk) >= must, (clock.t, len(on_disk), must)
        clock.t += 0.002
    w.close()
    assert _readable(tmp_path / "cut_0.mcap") == [float(k) for k in range(1500)]


def test_a_sigkilled_recording_reads_back_and_is_recovered(tmp_path: Path) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-c", WRITER_SCRIPT, str(tmp_path)], stdout=subprocess.PIPE, text=True
    )
    try:
        last = ""
        end = time.monotonic() + 30
        while time.monotonic() < end:
            last = proc.stdout.readline()  # type: ignore[union-attr]
            if last and int(last.split()[0]) >= 3000:
                break
        time.sleep(1.5)
        # the live writer holds its file: recovery leaves it alone
        assert is_unfinished(tmp_path / "crash_0.mcap")
        with pytest.raises(RecoverError, match="live recorder"):
            recover(tmp_path / "crash_0.mcap")
        assert recover_unfinished(tmp_path) == []
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    killed_ns = time.time_ns()
    path = tmp_path / "crash_0.mcap"
    with open(path, "rb") as f:  # no summary: the file was cut
        try:
            summary = make_reader(f).get_summary()
        except McapError:
            summary = None
        assert summary is None
    values, times = [], []
    with open(path, "rb") as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        try:
            for _s, _c, m, msg in reader.iter_decoded_messages(log_time_order=False):
                values.append(msg.position[0])
                times.append(m.log_time)
        except McapError:  # the truncated tail
            pass
    assert len(values) >= 3000
    assert values == [float(i) for i in range(len(values))]
    # (what a kill loses at most is the flush period, on the writer's clock: the test above; here
    # the gap also holds how long the writer's process was stalled before the kill: printed)
    print(f"SIGKILL: the last {(killed_ns - times[-1]) / 1e9:.3f} s before the kill were lost")
    size = path.stat().st_size

    # Started again in the same folder with the same stem, as after a crash: the killed file is
    # recovered in place (everything the streaming reader read, now with a summary), and the new
    # recording goes to the next index.
    w = McapBagWriter(tmp_path, "crash")
    w.add_topic("/hexa/drive_states", "sensor_msgs/msg/JointState")
    w.write("/hexa/drive_states", serialize_message(joint_state(0)), T0)
    w.close()
    assert w.files == [tmp_path / "crash_1.mcap"], w.files
    [report] = w.recovered
    assert report.messages == len(values) and report.topics == {"/hexa/drive_states": len(values)}
    assert report.bytes_read + report.bytes_lost == size and report.bytes_lost < 2_000_000
    assert any("nothing is overwritten" in n for n in w.notices), w.notices
    assert not is_unfinished(path)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == len(values)
        assert [m.position[0] for *_, m in reader.iter_decoded_messages()] == values
    with AnyReader([path]) as r:
        got = [rosbags_deserialize(r, raw, c.msgtype).position[0] for c, _, raw in r.messages()]
    assert got == values


def test_unwritable_path_raises_one_clear_error(tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    w = McapBagWriter(blocker / "bags")
    with pytest.raises(RecorderError, match="cannot create the recording directory"):
        w.start()
    assert w.failed
    w.add_topic("/x", "sensor_msgs/msg/JointState")  # stopped: no error again
    w.write("/x", b"\0\1\0\0", T0)
    w.close()
    assert w.dropped == 1


def test_full_disk_raises_once_then_stops(tmp_path: Path) -> None:
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full")
    w = McapBagWriter(tmp_path, opener=lambda p: open("/dev/full", "wb"), flush_period_s=0.0)
    w.add_topic("/x", "sensor_msgs/msg/JointState")
    data = serialize_message(joint_state(1))
    with pytest.raises(RecorderError, match="No space left on device"):
        for i in range(100):
            w.write("/x", data, T0 + i)
    assert w.failed and "recording stopped" in str(w.error)
    w.write("/x", data, T0)
    w.poll()
    w.close()
    assert w.dropped >= 1


def test_missing_definition_is_a_recorder_error(tmp_path: Path) -> None:
    w = McapBagWriter(tmp_path)
    with pytest.raises(RecorderError, match="no message definition for nopkg/msg/Nope"):
        w.add_topic("/x", "nopkg/msg/Nope")


def test_extra_metadata_in_the_open_file_and_every_rotated_one(tmp_path: Path) -> None:
    w = McapBagWriter(tmp_path, "m", max_bytes=6_000, run_metadata={"kp": "160"})
    w.add_topic("/hexa/drive_states", "sensor_msgs/msg/JointState")
    w.write("/hexa/drive_states", serialize_message(joint_state(0)), T0)
    w.add_metadata("parameters:/controller", {"kp": "[165.0]", "feedback_max_age": 0.05})  # type: ignore[dict-item]
    for i in range(1, 400):
        w.write("/hexa/drive_states", serialize_message(joint_state(i)), T0 + i)
    w.close()
    assert len(w.files) >= 2, w.files
    for f in w.files:
        with open(f, "rb") as fh:
            meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
        assert meta["parameters:/controller"] == {"kp": "[165.0]", "feedback_max_age": "0.05"}
        assert meta["hexa"] == {"kp": "160"}
    for bad in ("", "hexa", "rosbag2"):
        with pytest.raises(ValueError, match="metadata name"):
            w.add_metadata(bad, {})


def test_an_existing_bag_is_never_overwritten(tmp_path: Path) -> None:
    first = write_bag(tmp_path)
    before = first.files[0].read_bytes()
    second = write_bag(tmp_path)
    assert [f.name for f in second.files] == ["t_1.mcap"]
    assert first.files[0].read_bytes() == before
    assert any("t_1.mcap (nothing is overwritten)" in n for n in second.notices), second.notices
    assert second.recovered == []  # both were finished
