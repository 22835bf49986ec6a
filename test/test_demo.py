"""``make demo``'s program end to end: the whole HIL loop (four processes), checked against bounds.

Runs ``python -m hexa_bringup.demo`` (what ``make demo`` runs) on its own ROS domain, then checks
its summary (tracking RMS <= 0.5 mrad per drive, platform pose error <= 0.2 mm / 0.02 deg, the
unreachable goal rejected with its reason, every other goal reached, the controller never left
ENABLED, no non-zero command while disabled), the plots, and the bags with independent readers.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess]:
    out = tmp_path_factory.mktemp("demo")
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID="61",
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_LOG_DIR=str(out / "roslog"),
    )
    for k in ("CAN_INTERFACE", "CAN_CHANNEL", "TARGET"):
        env.pop(k, None)
    proc = subprocess.run(
        [sys.executable, "-m", "hexa_bringup.demo", "--out", str(out)],
        capture_output=True, text=True, timeout=300, env=env, cwd=ROOT,
    )  # fmt: skip
    print(proc.stdout[-4000:])
    print(proc.stderr[-2000:], file=sys.stderr)
    return out, proc


def test_demo_runs_the_scenario_and_prints_progress_and_summary(demo_run) -> None:
    out, proc = demo_run
    assert proc.returncode in (0, 1), proc.stdout[-3000:] + proc.stderr[-3000:]
    for text in ("circle", "tilt", "yaw", "reject", "=== hexa demo summary ==="):
        assert text in proc.stdout, text
    assert "moving, following error" in proc.stdout  # progress while it runs
    s = json.loads((out / "demo_summary.json").read_text())
    assert (proc.returncode == 0) == s["ok"]


def test_every_goal_does_what_it_should(demo_run) -> None:
    out, _ = demo_run
    s = json.loads((out / "demo_summary.json").read_text())
    assert s["scenario_completed"] is True, s["phases"]
    assert [p["phase"] for p in s["phases"]] == ["home", "circle", "tilt", "yaw", "reject", "back"]
    assert all(p["result"] == "reached" for p in s["phases"] if p["phase"] != "reject")
    assert "unreachable" in s["rejected_goal_reason"]
    assert s["nonzero_commands_while_disabled"] == 0
    assert s["can"]["rx_malformed"] == 0 and s["can"]["tx_frames"] > 1000
    assert s["tracking"]["samples"] > 5000


def test_drives_follow_within_the_bounds(demo_run) -> None:
    # Real time on this project's 2-core machines: the control process (one host cycle for
    # bridge, controller and setpoints), the C target in its own process at SCHED_FIFO, the CAN
    # tap and the recorder in theirs (docs/performance.md, "Session 6": every run's figures).
    out, run = demo_run
    s = json.loads((out / "demo_summary.json").read_text())
    why = {k: s.get(k) for k in ("errors", "controller_left_enabled", "host_cycle", "target_sim")}
    assert s["ok"] is True and not s["errors"] and not s["controller_left_enabled"], (
        f"{why}; the demo's last lines:\n" + "\n".join(run.stdout.splitlines()[-40:])
    )
    assert max(s["tracking"]["rms_mrad"]) <= 0.5, s["tracking"]
    assert s["pose_error"]["position_rms_mm"] <= 0.2, s["pose_error"]
    assert s["pose_error"]["angle_rms_deg"] <= 0.02, s["pose_error"]


def test_plots_and_bags_are_written(demo_run) -> None:
    out, _ = demo_run
    for name in ("demo_drives.png", "demo_pose_error.png", "demo_loop_period.png"):
        p = out / name
        assert p.stat().st_size > 20_000 and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    from rosbags.highlevel import AnyReader

    topics = out / "demo_bag" / "demo_topics_0.mcap"
    can_bag = out / "demo_bag" / "demo_can_0.mcap"
    with AnyReader([topics]) as r:
        counts: dict[str, int] = {}
        for c, _, raw in r.messages():
            r.deserialize(raw, c.msgtype)
            counts[c.topic] = counts.get(c.topic, 0) + 1
    for topic in ("/hexa/drive_setpoints", "/hexa/drive_states", "/hexa/drive_commands",
                  "/hexa/goal_status", "/hexa/goal_trajectory", "/hexa/goal_path",
                  "/hexa/controller/requests"):  # fmt: skip
        assert counts.get(topic, 0) > 0, (topic, counts)
    with AnyReader([can_bag]) as r:
        n = {"/hexa/can/rx": 0, "/hexa/can/tx": 0}
        for c, _, _raw in r.messages():
            n[c.topic] += 1
    s = json.loads((out / "demo_summary.json").read_text())
    # The CAN bag is the tap's (its own process, on the bus from before the target starts until
    # after it stops): every frame the target sent (less any a full peer queue lost, counted
    # by the target), and every frame the bridge sent: those it had counted when the summary
    # read its counters, and those of the last moments up to its DISABLE, which the target got.
    tg = s["target_sim"]
    assert abs(n["/hexa/can/rx"] - tg["frames_sent"]) <= tg["bus_dropped"], (n, tg)
    assert s["can"]["tx_frames"] <= n["/hexa/can/tx"], (n, s["can"])
    assert abs(n["/hexa/can/tx"] - tg["frames_received"]) <= 10, (n, tg)


def test_the_demo_stops_in_order_and_leaves_the_target_disabled(demo_run) -> None:
    """The drives are disabled, then the heartbeats stop: the target ends IDLE with no fault
    (not HEARTBEAT_TIMEOUT), and the printout says so."""
    out, proc = demo_run
    s = json.loads((out / "demo_summary.json").read_text())
    tg = s["target_sim"]
    assert (tg["state"], tg["faults"]) == ("IDLE", 0), tg
    assert "target left in state IDLE, faults 0x0000: an orderly stop" in proc.stdout


def test_the_demo_shows_its_payload_and_the_torques(demo_run) -> None:
    out, proc = demo_run
    s = json.loads((out / "demo_summary.json").read_text())
    assert s["payload"]["mass_kg"] == 3.0 and "payload: 3 kg" in proc.stdout
    st = s["steady_torque"]
    for applied, predicted in zip(st["measured_nm"], st["predicted_nm"], strict=True):
        # at rest the motors hold the inverse dynamics' torque, less what dry friction holds
        assert abs(predicted) > 0.5 and abs(applied - predicted) <= 0.09, st
