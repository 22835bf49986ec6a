"""``all_in_one`` as a user starts it: the nodes in one process with ``--record-path``, stopped by
SIGINT. The recorder runs on its own thread there (``RecorderNode.spin``); its bag must be finished,
hold the suite's streams, and carry each message's send time as ``publish_time``."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from procs import stop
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
        time.sleep(4.0)  # the recorder subscribes within 0.2 s of each publisher appearing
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
    # 500 Hz feedback for most of the 4 s (the recorder starts within a second)
    assert counts.get("/hexa/drive_states", 0) > 500, counts
    assert counts.get("/hexa/drive_setpoints", 0) > 500, counts
    assert len(delays) == counts["/hexa/drive_states"]
    # the send time is before the receive time, and not the same clock reading
    assert min(delays) >= 0, min(delays)
    assert sum(1 for d in delays if d > 0) > 0.99 * len(delays)
    assert sorted(delays)[len(delays) // 2] < 50_000_000, "median delivery over 50 ms"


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
