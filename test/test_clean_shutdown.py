"""Issue 14 (5): every node process ends on SIGINT and on SIGTERM with status 0 and no ERROR
line, while its deadline threads are running (the bridge on a real hexa_ipc bus with the C
target, so its cycle runs too).

"Running" is seen, not slept for: the target's socket on the channel before the bridge starts,
then each node's own output over DDS (drive states from the bridge's cycle, setpoints from
ik_service's stream, commands from the controller's loop, the recorder's diagnostics)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

from hexa_hil_bridge.ipc_bus import channel_dir

DOMAIN_ID = 20 + (os.getpid() + 71) % 80


def _wait(pred, what: str, procs: dict[str, subprocess.Popen[bytes]], tick=None) -> None:  # type: ignore[no-untyped-def]
    """Until ``pred()``; a process that exits meanwhile fails, and so do 60 s (a generous bound:
    what takes the time is the machine's speed)."""
    end = time.monotonic() + 60.0
    while not pred():
        for name, proc in procs.items():
            assert proc.poll() is None, f"{name} exited ({proc.returncode}) waiting for {what}"
        assert time.monotonic() < end, f"timed out waiting for {what}"
        if tick is None:
            time.sleep(0.05)
        else:
            tick()


def _all_running(procs: dict[str, subprocess.Popen[bytes]]) -> None:
    """Each node's own output over DDS, on this test's domain: their loops run."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    try:
        node = rclpy.create_node("clean_shutdown_test", context=context)
        seen: set[str] = set()
        for topic in ("/hexa/drive_states", "/hexa/drive_setpoints", "/hexa/drive_commands"):
            node.create_subscription(JointState, topic, lambda _m, t=topic: seen.add(t), 10)

        def on_diag(msg: DiagnosticArray) -> None:
            seen.update(st.name for st in msg.status)

        node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
        ex = SingleThreadedExecutor(context=context)
        ex.add_node(node)
        want = {"/hexa/drive_states", "/hexa/drive_setpoints", "/hexa/drive_commands",
                "hexa/recorder"}  # fmt: skip
        _wait(lambda: want <= seen, f"{want} (seen {seen})", procs,
              lambda: ex.spin_once(timeout_sec=0.05))  # fmt: skip
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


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
        # the target listens before the bridge starts: its socket is on the channel
        _wait(lambda: any(channel_dir(channel).glob(f"{target.pid}-*.sock")), "the target",
              {"target": target})  # fmt: skip
        procs = {n: _start(c, tmp_path / f"{n}.out", env) for n, c in nodes.items()}
        _all_running({"target": target, **procs})  # (the target's count says so below too)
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
