"""The replay process over real DDS: every message of a bag arrives, in order, paced by the bag's
times scaled by the rate; ``--clock`` publishes /clock with the bag time; a topic of an unknown
type is reported and the others still play.

The times are the DDS source timestamps (when replay published each message), not when this
process got to it. How close each comes to its deadline is printed, not asserted: that is the
machine's speed, and the schedule itself (deadlines, rate, offset, loop) is tested on a fake
clock in src/hexa_recording/test/test_replay.py. Here, what no load can change: the order, also
across topics, and a pace (at least half the scaled span of the bag: not all at once)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import rclpy
from procs import stop
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from hexa_msgs_py.msg import CanFrame
from hexa_recording.mcap_writer import McapBagWriter, QosEntry

DOMAIN_ID = 20 + (os.getpid() + 61) % 80
T0 = 1_700_000_000_000_000_000
MS = 1_000_000
JS, CAN = "/hexa/drive_states", "/hexa/can/rx"
N = 40
RATE = 2.0
DELAY = 2.5  # s before playing: discovery of the test's subscribers


def js_time(i: int) -> int:
    """20 ms steps, with two 200 ms pauses (so the timing is not just a constant rate)."""
    return T0 + (20 * i + 180 * (i >= 10) + 180 * (i >= 25)) * MS


#: The bag's publishers offered transient_local, so replay offers it too (depth 1000): this
#: test's subscriptions get every message even when DDS matches them after replay began (a
#: loaded machine: seen at the 25th message after the 2.5 s --delay). The order and the pace
#: are read from the source timestamps, so a late delivery changes neither.
LATCHED = (QosEntry(durability="transient_local", depth=1000),)


def write_bag(directory: Path, unknown: bool = False) -> Path:
    w = McapBagWriter(directory, "r")
    w.add_topic(JS, "sensor_msgs/msg/JointState", qos=LATCHED)
    w.add_topic(CAN, "hexa_msgs_py/msg/CanFrame", qos=LATCHED)
    if unknown:
        w.add_topic("/weird", "nopkg/msg/Nope", definition="int32 x\n")
    for i in range(N):
        m = JointState()
        m.name, m.position = ["drive_a1"], [float(i)]
        w.write(JS, serialize_message(m), js_time(i))
        f = CanFrame()
        f.id, f.dlc, f.data, f.is_rx = 0x200 + i, 1, [i], True
        w.write(CAN, serialize_message(f), js_time(i) + 7 * MS)
        if unknown:
            w.write("/weird", b"\x00\x01\x00\x00\x05\x00\x00\x00", js_time(i) + 1 * MS)
    w.close()
    return w.files[0]


def env(tmp_path: Path) -> dict[str, str]:
    e = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    e["ROS_LOG_DIR"] = str(tmp_path / "ros_log")
    return e


def replay(tmp_path: Path, *args: str, topics: dict[str, Any]) -> tuple[int, str, dict]:
    """Runs ``replay`` with ``args`` while subscribing here to ``topics`` (name → type);
    returns (exit code, output, topic → [(source timestamp (s), message)])."""
    got: dict[str, list[tuple[float, Any]]] = {t: [] for t in topics}
    context = rclpy.Context()
    log = tmp_path / "replay.out"
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    proc = None
    try:
        node = rclpy.create_node("replay_test_sub", context=context)
        latched = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)  # fmt: skip
        volatile = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        for name, msg_type in topics.items():
            qos = latched if name in (JS, CAN) else volatile  # (/clock is volatile)

            def cb(msg: Any, info: Any, name: str = name) -> None:  # (with the message info)
                got[name].append((info["source_timestamp"] * 1e-9, msg))

            node.create_subscription(msg_type, name, cb, qos)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        with open(log, "w") as out:
            proc = subprocess.Popen(
                [sys.executable, "-m", "hexa_recording.replay_node", *args],
                stdout=out, stderr=subprocess.STDOUT, env=env(tmp_path),
            )  # fmt: skip
        end = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.005)
        drain = time.monotonic() + 0.5
        while time.monotonic() < drain:
            executor.spin_once(timeout_sec=0.005)
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        if proc is not None and proc.poll() is None:
            stop(proc)
    assert proc is not None
    return proc.returncode, log.read_text(), got


def check_paced(sent: list[float], log_times: list[int], rate: float) -> None:
    """``sent`` (source timestamps) in order and paced like ``log_times`` scaled by ``rate``."""
    assert all(b > a for a, b in zip(sent, sent[1:], strict=False)), sent
    got = [b - a for a, b in zip(sent, sent[1:], strict=False)]
    want = [(b - a) / 1e9 / rate for a, b in zip(log_times, log_times[1:], strict=False)]
    errors = sorted(abs(g - w) for g, w in zip(got, want, strict=True))
    print(f"gap error: median {errors[len(errors) // 2] * 1e3:.3f} ms, "
          f"worst {errors[-1] * 1e3:.3f} ms")  # fmt: skip
    span, want_span = sent[-1] - sent[0], (log_times[-1] - log_times[0]) / 1e9 / rate
    assert span > 0.5 * want_span, (span, want_span)


def test_replay_publishes_everything_in_order_on_time(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "bag")
    rc, out, got = replay(
        tmp_path, str(bag), "--rate", str(RATE), "--delay", str(DELAY),
        topics={JS: JointState, CAN: CanFrame},
    )  # fmt: skip
    assert rc == 0, out
    assert "replay: 80 messages on 2 topics" in out, out
    assert [m.position[0] for _, m in got[JS]] == [float(i) for i in range(N)], out
    assert [m.id for _, m in got[CAN]] == [0x200 + i for i in range(N)], out
    check_paced([t for t, _ in got[JS]], [js_time(i) for i in range(N)], RATE)
    check_paced([t for t, _ in got[CAN]], [js_time(i) + 7 * MS for i in range(N)], RATE)
    # across topics too: each CAN frame (7 ms after its JointState in the bag) is published
    # after it, and before the next JointState
    js, can = [t for t, _ in got[JS]], [t for t, _ in got[CAN]]
    assert all(j < c for j, c in zip(js, can, strict=True)), (js, can)
    assert all(c < j for c, j in zip(can, js[1:], strict=False)), (js, can)
    offsets = [c - j for j, c in zip(js, can, strict=True)]
    print(f"CAN after its JointState: mean {sum(offsets) / N * 1e3:.2f} ms (the bag: 3.5 ms)")


def test_replay_clock_topic_filter_and_unknown_type(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "bag", unknown=True)
    rc, out, got = replay(
        tmp_path, str(bag), "--rate", "4", "--delay", str(DELAY), "--clock",
        "--topics", JS, "/weird", topics={JS: JointState, CAN: CanFrame, "/clock": Clock},
    )  # fmt: skip
    assert rc == 0, out
    assert "topic /weird: unknown message type 'nopkg/msg/Nope'" in out, out
    assert "skipped /weird" in out and "/clock" in out, out
    assert [m.position[0] for _, m in got[JS]] == [float(i) for i in range(N)], out
    assert got[CAN] == []  # filtered out
    # /clock is volatile (as ros2 bag play's): what a late match missed is its start; the rest
    # is each message's bag time, in order, to the last
    clock = [m.clock.sec * 1_000_000_000 + m.clock.nanosec for _, m in got["/clock"]]
    want = [js_time(i) for i in range(N)]
    assert clock and clock == want[len(want) - len(clock) :], out
