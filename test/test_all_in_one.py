"""``all_in_one`` as a user starts it: the nodes in one process with ``--record-path``, stopped by
SIGINT. The recorder runs on its own thread there (``RecorderNode.spin``); its bag must be finished,
hold the suite's streams, and carry each message's send time as ``publish_time``.

It is stopped once the recorder's own diagnostics say it has recorded 600 drive states and 600
setpoints (seen over DDS here), not after a fixed time: how soon that is, is the machine's
speed; the bag must then hold at least those."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from procs import stop
from rclpy.executors import SingleThreadedExecutor
from rosbags.highlevel import AnyReader

DOMAIN_ID = 20 + (os.getpid() + 29) % 80


def test_all_in_one_records_and_stops_on_sigint(tmp_path: Path) -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_LOG_DIR=str(tmp_path / "ros_log"))  # fmt: skip
    log = tmp_path / "all_in_one.out"
    bag = tmp_path / "bag"
    cmd = [sys.executable, "-m", "hexa_bringup.all_in_one", "--record-path", str(bag)]
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env)
    try:
        end = time.monotonic() + 60
        while "all_in_one: running" not in log.read_text():
            assert proc.poll() is None, log.read_text()
            assert time.monotonic() < end, log.read_text()
            time.sleep(0.1)
        wait_recorded(proc, log, 600)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
    finally:
        stop(proc)
    text = log.read_text()
    assert proc.returncode == 0, text
    files = sorted(bag.glob("*.mcap"))
    assert files, text
    counts: dict[str, int] = {}
    delays: list[int] = []
    with AnyReader(files) as reader:
        for conn in reader.connections:
            counts[conn.topic] = counts.get(conn.topic, 0) + conn.msgcount
    from mcap.reader import make_reader

    for f in files:
        with open(f, "rb") as fh:
            r = make_reader(fh)
            assert r.get_summary() is not None, f  # finished on SIGINT
            for _s, _ch, m in r.iter_messages(topics=["/hexa/drive_states"]):
                delays.append(m.log_time - m.publish_time)
    # every message the recorder had counted before the SIGINT is in the finished bag
    assert counts.get("/hexa/drive_states", 0) >= 600, counts
    assert counts.get("/hexa/drive_setpoints", 0) >= 600, counts
    assert len(delays) == counts["/hexa/drive_states"]
    # the send time is before the receive time, and not the same clock reading (how long the
    # delivery took is the machine's speed: printed)
    assert min(delays) >= 0, min(delays)
    assert sum(1 for d in delays if d > 0) > 0.99 * len(delays)
    print(f"all_in_one: median delivery {sorted(delays)[len(delays) // 2] / 1e6:.2f} ms")


def wait_recorded(proc: subprocess.Popen[bytes], log: Path, n: int) -> None:
    """Until the recorder's diagnostics count ``n`` drive states and setpoints received."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    try:
        node = rclpy.create_node("all_in_one_test", context=context)
        got: dict[str, int] = {}

        def on_diag(msg: DiagnosticArray) -> None:
            for st in msg.status:
                if st.name == "hexa/recorder":
                    got.update({kv.key: int(kv.value) for kv in st.values
                                if kv.key.startswith("received ")})  # fmt: skip

        node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
        ex = SingleThreadedExecutor(context=context)
        ex.add_node(node)
        end = time.monotonic() + 60
        topics = ("received /hexa/drive_states", "received /hexa/drive_setpoints")
        while not all(got.get(t, 0) >= n for t in topics):
            assert proc.poll() is None, log.read_text()
            assert time.monotonic() < end, (got, log.read_text()[-2000:])
            ex.spin_once(timeout_sec=0.05)
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_a_target_process_that_fails_to_start_fails_the_suite(tmp_path: Path) -> None:
    """The target is a process of its own on hexa_ipc: when it exits at once (here a bad
    --rate), Suite.start says so instead of running on without a target."""
    script = (
        "import sys\n"
        "from hexa_bringup.all_in_one import Suite, SuiteError\n"
        "s = Suite(['hil_bridge', 'target_sim'], interface='hexa_ipc', channel='bad_target',\n"
        "          target_args=['--rate', '-1'])\n"
        "try:\n"
        "    s.start()\n"
        "except SuiteError as exc:\n"
        "    print('SuiteError:', exc)\n"
        "    sys.exit(3)\n"
        "finally:\n"
        "    s.stop()\n"
    )
    env = dict(os.environ, ROS_DOMAIN_ID=str(20 + os.getpid() % 70),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_LOG_DIR=str(tmp_path / "log"),
               XDG_RUNTIME_DIR=str(tmp_path))  # fmt: skip
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=60, env=env
    )
    assert proc.returncode == 3, proc.stdout + proc.stderr
    assert "target_sim exited with status 2" in proc.stdout, proc.stdout
    assert "rate_hz" in proc.stderr or "rate" in proc.stderr, proc.stderr
