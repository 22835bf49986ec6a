"""Issue 14 (5): every node process ends on SIGINT and on SIGTERM with status 0 and no ERROR
line, while its deadline threads are running (the bridge on a real hexa_ipc bus with the C
target, so its cycle runs too)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

DOMAIN_ID = 20 + (os.getpid() + 71) % 80


def _start(cmd: list[str], log: Path, env: dict[str, str]) -> subprocess.Popen[bytes]:
    with open(log, "w") as out:
        return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_nodes_stop_cleanly(tmp_path: Path, sig: signal.Signals) -> None:
    channel = f"shutdown_{os.getpid()}_{sig.name}"
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env["ROS_LOG_DIR"] = str(tmp_path / "ros_log")
    py = sys.executable
    target = _start(
        [py, "-m", "hexa_hil_bridge.target_sim", "--interface", "hexa_ipc", "--channel", channel],
        tmp_path / "target.out", env,
    )  # fmt: skip
    nodes = {
        "ik_service": [py, "-m", "hexa_kinematics.ik_service_node"],
        "controller": [py, "-m", "hexa_controller.controller_node"],
        "hil_bridge": [py, "-m", "hexa_hil_bridge.hil_bridge_node", "--ros-args",
                       "-p", "interface:=hexa_ipc", "-p", f"channel:={channel}"],
        "recorder": [py, "-m", "hexa_recording.recorder_node", "--ros-args",
                     "-p", f"path:={tmp_path / 'bag'}", "-p", "stem:=r"],
    }  # fmt: skip
    procs = {}
    try:
        time.sleep(1.0)  # the target listens before the bridge starts
        procs = {n: _start(c, tmp_path / f"{n}.out", env) for n, c in nodes.items()}
        time.sleep(5.0)  # up, and their loops running (the target's count says so below)
        for proc in procs.values():
            assert proc.poll() is None
            os.kill(proc.pid, sig)
        for name, proc in procs.items():
            proc.wait(timeout=20)
            out = (tmp_path / f"{name}.out").read_text()
            assert proc.returncode == 0, (name, proc.returncode, out)
            bad = [ln for ln in out.splitlines() if "ERROR" in ln or "Traceback" in ln]
            assert bad == [], (name, bad)
        target.send_signal(signal.SIGTERM)
        target.wait(timeout=10)
        summary = (tmp_path / "target.out").read_text()
        received = int(summary.split("received ")[1].split(",")[0])
        assert received > 20, summary  # the bridge talked to it all along (heartbeats)
    finally:
        for proc in [*procs.values(), target]:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
