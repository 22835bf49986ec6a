"""The ROS-free replay core: bag reading (order across rotated files, topic filter, truncated
files), the schedule (start offset, rate scaling, loop) on a fake clock, and the CLI's argument
errors."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from hexa_msgs_py.msg import CanFrame
from hexa_recording.mcap_writer import McapBagWriter
from hexa_recording.replay import (
    MAX_SLEEP_S,
    BagMessage,
    ReplayError,
    bag_files,
    bag_info,
    deadline,
    play,
    read_bag,
    validate,
)
from hexa_recording.replay_node import main

T0 = 1_700_000_000_000_000_000
MS = 1_000_000
N = 50
JS, CAN = "/hexa/drive_states", "/hexa/can/rx"


def joint_state(i: int) -> bytes:
    m = JointState()
    m.name, m.position = ["drive_a1"], [float(i)]
    return serialize_message(m)


def can_frame(i: int) -> bytes:
    m = CanFrame()
    m.id, m.dlc, m.data, m.is_rx = 0x100 + i, 1, [i % 256], True
    return serialize_message(m)


def write_bag(directory: Path, **kw) -> list[Path]:  # type: ignore[no-untyped-def]
    """JointState i at T0 + 10 i ms, CanFrame i at T0 + 10 i + 3 ms; written out of log-time
    order within each pair (CAN first) to check that reading sorts."""
    w = McapBagWriter(directory, "b", **kw)
    w.add_topic(JS, "sensor_msgs/msg/JointState")
    w.add_topic(CAN, "hexa_msgs_py/msg/CanFrame")
    for i in range(N):
        w.write(CAN, can_frame(i), T0 + (10 * i + 3) * MS)
        w.write(JS, joint_state(i), T0 + 10 * i * MS)
    w.close()
    return w.files


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("bag")
    write_bag(d)
    return d / "b_0.mcap"


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        assert s > 0
        self.sleeps.append(s)
        self.t += s


def run(bag: Path, **kw):  # type: ignore[no-untyped-def]
    files = bag_files(bag)
    info = bag_info(files)
    clock = FakeClock()
    out: list[tuple[float, BagMessage]] = []
    stats = play(
        lambda: read_bag(files),
        lambda m: out.append((clock() - 100.0, m)),
        bag_start_ns=info.start_ns,
        bag_end_ns=info.end_ns,
        clock=clock,
        sleep=clock.sleep,
        **kw,
    )
    return out, stats


def expected_times() -> list[int]:
    return sorted([T0 + 10 * i * MS for i in range(N)] + [T0 + (10 * i + 3) * MS for i in range(N)])


def test_reads_in_log_time_order_with_types_and_bytes(bag: Path) -> None:
    msgs = list(read_bag(bag_files(bag)))
    assert [m.log_time_ns for m in msgs] == expected_times()
    assert [m.topic for m in msgs[:4]] == [JS, CAN, JS, CAN]
    assert {m.topic: m.type_name for m in msgs} == {
        JS: "sensor_msgs/msg/JointState",
        CAN: "hexa_msgs_py/msg/CanFrame",
    }
    js = [deserialize_message(m.data, JointState).position[0] for m in msgs if m.topic == JS]
    assert js == [float(i) for i in range(N)]
    can = [deserialize_message(m.data, CanFrame).id for m in msgs if m.topic == CAN]
    assert can == [0x100 + i for i in range(N)]


def test_bag_info(bag: Path) -> None:
    info = bag_info(bag_files(bag))
    assert info.start_ns == T0 and info.end_ns == T0 + (10 * (N - 1) + 3) * MS
    assert info.counts == {JS: N, CAN: N} and info.message_count == 2 * N
    assert info.types[CAN] == "hexa_msgs_py/msg/CanFrame"
    assert "reliability" in info.qos[JS]
    only = bag_info(bag_files(bag), [CAN])
    assert only.counts == {CAN: N} and only.start_ns == T0 + 3 * MS


def test_rotated_directory_is_read_in_order(tmp_path: Path) -> None:
    ticks = iter(range(1_000_000))
    files = write_bag(tmp_path, max_seconds=7.0, clock=lambda: float(next(ticks)))
    assert len(files) >= 11  # b_10 and beyond
    found = bag_files(tmp_path)
    assert found == files  # natural order (b_2 before b_10)
    msgs = list(read_bag(found))
    assert [m.log_time_ns for m in msgs] == expected_times()
    assert bag_files([str(f) for f in files]) == files
    assert bag_info(found).message_count == 2 * N


def test_truncated_file_reads_up_to_the_break(tmp_path: Path, bag: Path) -> None:
    cut = tmp_path / "cut.mcap"
    data = bag.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    msgs = list(read_bag([cut]))
    assert len(msgs) < 2 * N
    times = [m.log_time_ns for m in msgs]
    assert times == sorted(times) and set(times) <= set(expected_times())


def test_topic_filter(bag: Path) -> None:
    assert {m.topic for m in read_bag(bag_files(bag), [CAN])} == {CAN}
    out, stats = run(bag, topics=[JS])
    assert [m.topic for _, m in out] == [JS] * N and stats.counts == {JS: N}


def test_schedule_at_rate_1_matches_the_bag(bag: Path) -> None:
    out, stats = run(bag)
    assert stats.published == 2 * N and stats.loops == 1 and not stats.stopped
    times = [t for t, _ in out]
    want = [(lt - T0) / 1e9 for lt in expected_times()]
    assert times == pytest.approx(want, abs=1e-9)
    assert stats.max_late_s == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("rate", [0.5, 2.0, 10.0])
def test_rate_scales_the_schedule(bag: Path, rate: float) -> None:
    out, _ = run(bag, rate=rate)
    times = [t for t, _ in out]
    want = [(lt - T0) / 1e9 / rate for lt in expected_times()]
    assert times == pytest.approx(want, abs=1e-9)
    assert deadline(T0 + 500 * MS, T0, rate) == pytest.approx(0.5 / rate)


def test_start_offset_skips_and_shifts(bag: Path) -> None:
    out, stats = run(bag, start_offset=0.2, rate=2.0)
    kept = [lt for lt in expected_times() if lt >= T0 + 200 * MS]
    assert [m.log_time_ns for _, m in out] == kept and stats.published == len(kept)
    assert out[0][0] == pytest.approx(0.0, abs=1e-9)
    want = [(lt - T0 - 200 * MS) / 1e9 / 2.0 for lt in kept]
    assert [t for t, _ in out] == pytest.approx(want, abs=1e-9)


def test_loop_repeats_with_the_bag_period(bag: Path) -> None:
    out, stats = run(bag, loop=True, max_loops=3, start_offset=0.1)
    per = [lt for lt in expected_times() if lt >= T0 + 100 * MS]
    assert stats.loops == 3 and stats.published == 3 * len(per)
    assert [m.log_time_ns for _, m in out] == per * 3
    period = (per[-1] - per[0]) / 1e9
    times = [t for t, _ in out]
    assert times[len(per)] == pytest.approx(period, abs=1e-9)
    assert times[2 * len(per)] == pytest.approx(2 * period, abs=1e-9)
    assert times == sorted(times)


def test_loop_stops_on_request(bag: Path) -> None:
    files = bag_files(bag)
    info = bag_info(files)
    clock = FakeClock()
    n = {"pub": 0}

    def publish(_m: BagMessage) -> None:
        n["pub"] += 1

    stats = play(
        lambda: read_bag(files),
        publish,
        bag_start_ns=info.start_ns,
        bag_end_ns=info.end_ns,
        loop=True,
        clock=clock,
        sleep=clock.sleep,
        should_stop=lambda: n["pub"] >= 250,
    )
    assert stats.stopped and stats.published == 250 and stats.loops == 2


def test_sleeps_are_short_and_to_absolute_deadlines(bag: Path) -> None:
    files = bag_files(bag)
    info = bag_info(files)
    clock = FakeClock()
    times: list[float] = []

    def publish(_m: BagMessage) -> None:
        times.append(clock() - 100.0)
        clock.t += 0.0007  # a slow publish does not shift the later deadlines

    play(
        lambda: read_bag(files),
        publish,
        bag_start_ns=info.start_ns,
        bag_end_ns=info.end_ns,
        rate=0.1,
        clock=clock,
        sleep=clock.sleep,
    )
    assert max(clock.sleeps) <= MAX_SLEEP_S + 1e-12  # stop requests are seen promptly
    want = [(lt - T0) / 1e9 / 0.1 for lt in expected_times()]
    assert times == pytest.approx(want, abs=1e-9)


def test_validate(bag: Path) -> None:
    info = bag_info(bag_files(bag))
    validate(info, 1.0, 0.4)
    for rate, offset, text in [(0.0, 0.0, "rate"), (-1.0, 0.0, "rate"), (1.0, 1.0, "beyond")]:
        with pytest.raises(ReplayError, match=text):
            validate(info, rate, offset)
    with pytest.raises(ReplayError, match="not found"):
        bag_files("/nonexistent/x.mcap")


def test_cli_argument_errors_exit_2(
    bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cases = [
        ([str(tmp_path / "missing.mcap")], "not found"),
        ([str(bag), "--rate", "0"], "rate must be > 0"),
        ([str(bag), "--start-offset", "5"], "beyond the end"),
        ([str(bag), "--topics", "/nope"], "none of the topics"),
        ([str(tmp_path)], "no .mcap file"),
    ]
    shutil.rmtree(tmp_path / "missing.mcap", ignore_errors=True)
    for argv, text in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert "replay: error:" in err and text in err, err


def test_read_bag_from_a_start_time(bag: Path) -> None:
    start = T0 + 203 * MS
    msgs = list(read_bag(bag_files(bag), None, start))
    assert [m.log_time_ns for m in msgs] == [t for t in expected_times() if t >= start]
