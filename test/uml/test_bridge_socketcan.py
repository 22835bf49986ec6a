"""hil_bridge and target_sim as separate processes on a real SocketCAN vcan0 (inside UML).

At a reduced cycle rate (Python runs several times slower inside User-Mode Linux): the bridge
node and target_sim talk over vcan0; this test is an outside ROS client (drive states, services,
diagnostics) and uses can-utils as an outside CAN client: `candump` checks the frame ids and
rates on the wire, `cansend` injects malformed frames the bridge must count and fault on.
"""

from __future__ import annotations

import itertools
import math
import os
import re
import shutil
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from procs import stop
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from hexa_hil_bridge import protocol as p

# Hz, target and bridge. Inside UML every syscall is slow: at 100 Hz the target, the bridge and
# this test took ~40 %, ~36 % and ~40 % of UML's one CPU (`ps`), and a bridge stall of 170-240 ms
# tripped the target's command watchdog in 4 runs of 14 on a busy host (docs/performance.md).
RATE = 50.0
HEARTBEAT = 0.1  # s, the bridge's heartbeat period
DOMAIN_ID = 40 + os.getpid() % 40
KP, KD = 10.0, 1.1  # soft PD (wn = 15 rad/s) for the slow loop through DDS inside UML
TARGET_YAML = f"""
rate_hz: {RATE}
firmware:
  command_timeout: 0.3
  heartbeat_timeout: 1.0
"""
BRIDGE_ARGS = [
    "--ros-args",
    "-p",
    "interface:=socketcan",
    "-p",
    "channel:=vcan0",
    "-p",
    f"cycle_rate:={RATE}",
    "-p",
    f"heartbeat_period:={HEARTBEAT}",
    "-p",
    # longer than the target's 0.3 s: the bridge resends the last command through a stall of
    # this test's PD loop, so only a stall of the bridge itself trips the target's watchdog
    "command_timeout:=0.5",
    "-p",
    "silent_cycles:=20",
    "-p",
    "malformed_limit:=20",
    "-p",
    "diagnostics_period:=0.25",
]


@pytest.fixture(scope="module")
def rig(tmp_path_factory):  # type: ignore[no-untyped-def]
    for tool in ("candump", "cansend"):
        assert shutil.which(tool), (
            f"{tool} missing: apt-get install can-utils (tools/install_uml.sh)"
        )
    tmp = tmp_path_factory.mktemp("bridge_socketcan")
    (tmp / "target.yaml").write_text(TARGET_YAML)
    env = dict(
        os.environ,
        ROS_DOMAIN_ID=str(DOMAIN_ID),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_LOG_DIR=str(tmp / "ros_log"),
    )
    procs = []
    logs = {}
    try:
        for name, cmd in (
            (
                "target",
                [
                    sys.executable,
                    "-m",
                    "hexa_hil_bridge.target_sim",
                    "--interface",
                    "socketcan",
                    "--channel",
                    "vcan0",
                    "--config",
                    str(tmp / "target.yaml"),
                ],
            ),
            ("bridge", [sys.executable, "-m", "hexa_hil_bridge.hil_bridge_node", *BRIDGE_ARGS]),
        ):
            logs[name] = tmp / f"{name}.out"
            procs.append(
                subprocess.Popen(
                    cmd, stdout=open(logs[name], "w"), stderr=subprocess.STDOUT, env=env
                )
            )
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=DOMAIN_ID)
        node = rclpy.create_node("socketcan_test_client", context=context)
        ex = SingleThreadedExecutor(context=context)
        ex.add_node(node)
        state = {"states": [], "diag": {}, "hold": None}
        pub = node.create_publisher(JointState, "/hexa/drive_commands", 10)

        def on_state(msg: JointState) -> None:
            state["states"].append(msg)
            if state["hold"] is not None:
                cmd = JointState()
                cmd.name = list(msg.name)
                cmd.effort = [
                    max(-5.0, min(5.0, KP * (t - q) - KD * v))
                    for t, q, v in zip(state["hold"], msg.position, msg.velocity, strict=True)
                ]
                pub.publish(cmd)

        def on_diag(msg: DiagnosticArray) -> None:
            for s in msg.status:
                if s.name == "hexa/hil_bridge":
                    state["diag"] = {kv.key: kv.value for kv in s.values}

        node.create_subscription(JointState, "/hexa/drive_states", on_state, 50)
        node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)

        def wait(pred, what: str, timeout: float = 60.0) -> None:  # type: ignore[no-untyped-def]
            end = time.monotonic() + timeout
            while not pred():
                for n, pr in zip(("target", "bridge"), procs, strict=True):
                    assert pr.poll() is None, f"{n} exited:\n{logs[n].read_text()}"
                assert time.monotonic() < end, (
                    f"timed out waiting for {what}; diag {state['diag']}\n"
                    + "\n".join(f"--- {n}:\n{logs[n].read_text()[-2000:]}" for n in logs)
                )
                ex.spin_once(timeout_sec=0.02)

        def call(srv, name, req):  # type: ignore[no-untyped-def]
            c = node.create_client(srv, name)
            wait(lambda: c.wait_for_service(timeout_sec=0.0), f"service {name}")
            fut = c.call_async(req)
            wait(fut.done, f"answer from {name}")
            node.destroy_client(c)
            return fut.result()

        def fresh_diag() -> dict:
            state["diag"] = {}
            wait(lambda: bool(state["diag"]), "diagnostics")
            return state["diag"]

        wait(lambda: len(state["states"]) > 5, "first drive states over vcan0")
        yield {
            "state": state,
            "wait": wait,
            "call": call,
            "fresh_diag": fresh_diag,
            "ex": ex,
            "tmp": tmp,
        }
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    finally:
        for pr in reversed(procs):
            stop(pr)


_CANDUMP_LINE = re.compile(r"^\(([\d.]+)\) vcan0 ([0-9A-F]{3})#([0-9A-F]*)$")


def _start_candump(tmp: Path) -> tuple[subprocess.Popen, Path]:
    """``candump -L vcan0`` in the background. Started before enabling: forking this process
    takes ~0.1 s inside UML, and while it forks the test's PD loop (the commands) stands still."""
    out = tmp / "candump.log"
    f = open(out, "w")  # noqa: SIM115 - the child keeps it open; closed with the process
    proc = subprocess.Popen(["candump", "-L", "vcan0"], stdout=f, stderr=subprocess.STDOUT)
    f.close()
    return proc, out


def _stop_candump(dump: tuple[subprocess.Popen, Path]) -> list[tuple[float, int, bytes]]:
    """Stop candump; its frames as (kernel time stamp, id, data)."""
    proc, out = dump
    stop(proc)
    rows = []
    for line in out.read_text().splitlines():
        m = _CANDUMP_LINE.match(line.strip())
        if m:
            rows.append((float(m.group(1)), int(m.group(2), 16), bytes.fromhex(m.group(3))))
    return rows


def _status_state(data: bytes) -> p.State | None:
    """A TARGET_STATUS frame's state; None if it does not decode (the story must not raise)."""
    try:
        return p.decode(p.ID_STATUS, data).state  # type: ignore[union-attr]
    except p.ProtocolError:
        return None


def _wire_story(rows: list[tuple[float, int, bytes]], t_enabled: float) -> str:
    """For a failure: when the target's status first said FAULT, and the longest gaps between
    the host's command frames up to then (times from the moment the test saw ENABLED)."""
    fault_at = next(
        (t for t, arb, data in rows if arb == p.ID_STATUS and _status_state(data) == p.State.FAULT),
        None,
    )
    end = fault_at if fault_at is not None else math.inf
    cmd = [t for t, arb, _ in rows if arb == p.ID_COMMAND[0] and t <= end]
    if fault_at is not None:
        cmd.append(fault_at)  # the silence up to the fault counts too
    gaps = sorted(((b - a, a - t_enabled) for a, b in itertools.pairwise(cmd)), reverse=True)[:3]
    at = "never" if fault_at is None else f"{fault_at - t_enabled:+.3f} s"
    return f"status FAULT at {at}; longest command gaps up to it (ms, at s): " + ", ".join(
        f"{g * 1e3:.0f} at {a:+.2f}" for g, a in gaps
    )


def test_enable_and_hold_over_socketcan_with_candump(rig) -> None:  # type: ignore[no-untyped-def]
    st, wait, call, fresh = rig["state"], rig["wait"], rig["call"], rig["fresh_diag"]
    wait(lambda: fresh().get("target_state") == "IDLE", "target IDLE")
    dump = _start_candump(rig["tmp"])
    try:
        assert call(Trigger, "/hexa/hil_bridge/reset", Trigger.Request()).success
        wait(lambda: fresh().get("target_faults") == "none", "REBOOTED acknowledged")
        st["hold"] = list(st["states"][-1].position)
        assert call(SetBool, "/hexa/hil_bridge/enable", SetBool.Request(data=True)).success
        wait(lambda: fresh().get("target_state") == "ENABLED", "target ENABLED")
        t_on = time.time()  # the guest's wall clock, as candump's kernel stamps
        window = 3.0
        wait(lambda: time.time() > t_on + window, "the hold window")  # the PD loop keeps going
        t_off = time.time()
        d = fresh()
    finally:
        rows = _stop_candump(dump)
    assert d["target_state"] == "ENABLED" and d["bridge_faults"] == "none", (
        f"target {d['target_state']} ({d.get('target_faults')}), bridge {d['bridge_faults']}; "
        f"{_wire_story(rows, t_on)}: {d}"
    )
    ids = Counter(arb for t, arb, _ in rows if t_on <= t <= t_off)
    # On the wire, seen by an outside client: every feedback id at the cycle rate, the commands
    # at the cycle rate, the heartbeats at their period, status and effort every 40 ms.
    for arb in p.ID_FEEDBACK:
        assert 0.5 * RATE * window <= ids[arb] <= 1.2 * RATE * window, (hex(arb), ids)
    for arb in p.ID_COMMAND:
        assert ids[arb] >= 0.3 * RATE * window, (hex(arb), ids)  # sent while commands are fresh
    beats = window / HEARTBEAT
    assert 0.5 * beats <= ids[p.ID_HEARTBEAT] <= 1.3 * beats, ids
    assert 0.5 * 25 * window <= ids[p.ID_STATUS] <= 1.3 * 25 * window, ids
    assert {arb for _, arb, _ in rows} <= p.HOST_IDS | p.TARGET_IDS, ids
    worst = max(
        abs(q - t) for s in st["states"][-50:] for q, t in zip(s.position, st["hold"], strict=True)
    )
    assert math.degrees(worst) < 1.0, math.degrees(worst)


def test_cansend_malformed_frames_are_counted_and_fault(rig) -> None:  # type: ignore[no-untyped-def]
    st, wait, call, fresh = rig["state"], rig["wait"], rig["call"], rig["fresh_diag"]
    st["hold"] = None  # the test's PD stops; disable first so the target is not left enabled
    assert call(SetBool, "/hexa/hil_bridge/enable", SetBool.Request(data=False)).success
    wait(lambda: fresh().get("target_state") in ("IDLE", "FAULT"), "target disabled")
    before = int(fresh()["rx_malformed"])
    for _ in range(3):  # a feedback id with the wrong length: malformed for the bridge
        subprocess.run(["cansend", "vcan0", "200#01"], check=True)
    wait(lambda: int(fresh().get("rx_malformed", before)) >= before + 3, "3 malformed counted")
    assert fresh()["bridge_faults"] == "none"  # a few bad frames are counted, not a fault
    # A burst: 40 such frames 2 ms apart (cangen, can-utils) -> MALFORMED_BURST.
    subprocess.run(
        ["cangen", "vcan0", "-I", "200", "-L", "1", "-D", "01", "-g", "2", "-n", "40"], check=True
    )
    wait(lambda: "MALFORMED_BURST" in fresh().get("bridge_faults", ""), "MALFORMED_BURST")
    d = fresh()
    assert d["commanding"] == "False"
    assert int(d["rx_malformed"]) >= before + 43
    # Enabling is refused until an explicit reset.
    res = call(SetBool, "/hexa/hil_bridge/enable", SetBool.Request(data=True))
    assert not res.success and "reset" in res.message
    assert call(Trigger, "/hexa/hil_bridge/reset", Trigger.Request()).success
    wait(lambda: fresh().get("bridge_faults") == "none", "bridge faults cleared")
