"""hil_bridge and target_sim as separate processes on a real SocketCAN vcan0 (inside UML).

At a reduced cycle rate (Python runs several times slower inside User-Mode Linux): the bridge
node and target_sim talk over vcan0; this test is an outside ROS client (drive states, services,
diagnostics) and uses can-utils as an outside CAN client: `candump` records the wire, `cansend`
injects malformed frames the bridge must count and fault on.

What is shown here is the wiring and the order of events on the wire, from candump's record:
the test's commands (over DDS) reach vcan0, the target answers, ENABLED follows the host's
ENABLE, FAULT follows the end of the commands. Not how long the loop holds: this test's PD
(over DDS, in UML's one slow CPU, at normal priority) is the controller, and a stall of it trips
the target's watchdog, which is right and no measure of the bridge. The hold and the watchdog's
timing are measured on the simulated clock (src/hexa_hil_bridge/test/test_bridge_lockstep.py).
"""

from __future__ import annotations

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
        state = {"states": [], "diag": {}, "hold": None, "sent": set()}
        pub = node.create_publisher(JointState, "/hexa/drive_commands", 10)

        def command(msg: JointState) -> None:
            cmd = JointState()
            cmd.name = list(msg.name)
            cmd.effort = [
                max(-5.0, min(5.0, KP * (t - q) - KD * v))
                for t, q, v in zip(state["hold"], msg.position, msg.velocity, strict=True)
            ]
            pub.publish(cmd)
            state["sent"].add(tuple(round(e / 0.001) for e in cmd.effort))

        def on_state(msg: JointState) -> None:
            state["states"].append(msg)
            if state["hold"] is not None:
                command(msg)

        def on_timer() -> None:
            # also every 0.1 s from the newest state: when UML's one slow CPU makes the bridge
            # skip late drive states (as it should), the commands still come (within the
            # bridge's command_timeout of 0.5 s)
            if state["hold"] is not None and state["states"]:
                command(state["states"][-1])

        node.create_timer(0.1, on_timer)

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


def _decoded(rows: list[tuple[float, int, bytes]]) -> list[tuple[float, int, object]]:
    """The frames of candump's record, decoded (every one must decode: CRC, length, range)."""
    out = []
    for t, arb, data in rows:
        try:
            out.append((t, arb, p.decode(arb, data)))
        except p.ProtocolError as exc:
            raise AssertionError(f"a frame on the wire does not decode: {arb:#x}#{data.hex()}: "
                                 f"{exc}") from None  # fmt: skip
    return out


def _first(frames: list[tuple[float, int, object]], pred) -> int:  # type: ignore[no-untyped-def]
    """Index of the first frame for which ``pred(arb, msg)`` holds (ValueError: none)."""
    return next(i for i, (_t, arb, msg) in enumerate(frames) if pred(arb, msg))


def test_enable_and_command_over_socketcan_in_sequence_with_candump(rig) -> None:  # type: ignore[no-untyped-def]
    st, wait, call, fresh = rig["state"], rig["wait"], rig["call"], rig["fresh_diag"]
    wait(lambda: fresh().get("target_state") == "IDLE", "target IDLE")
    dump = _start_candump(rig["tmp"])
    try:
        assert call(Trigger, "/hexa/hil_bridge/reset", Trigger.Request()).success
        wait(lambda: fresh().get("target_faults") == "none", "REBOOTED acknowledged")
        st["hold"] = list(st["states"][-1].position)
        assert call(SetBool, "/hexa/hil_bridge/enable", SetBool.Request(data=True)).success
        # the PD's commands flow for a while: 20 command frames on the wire (whatever the
        # target's state meanwhile; the bridge may skip late drive states, so they are counted
        # where they end up), then none: the target's watchdog must brake
        seen = {"n": 0, "at": 0.0}

        def commands_on_the_wire() -> int:  # (read every 0.5 s: a file on hostfs is dear)
            if time.monotonic() - seen["at"] > 0.5:
                seen["at"] = time.monotonic()
                seen["n"] = dump[1].read_text().count(" vcan0 100#")
            return seen["n"]

        wait(lambda: commands_on_the_wire() >= 20, "20 command frames under the PD")
        st["hold"] = None
        wait(lambda: fresh().get("target_state") == "FAULT", "target FAULT")
        d = fresh()
    finally:
        rows = _stop_candump(dump)
    assert "COMMAND_TIMEOUT" in d["target_faults"], d
    frames = _decoded(rows)
    ids = Counter(arb for _t, arb, _m in frames)
    # On the wire, seen by an outside client: every id of the protocol, and nothing else.
    assert set(ids) == p.HOST_IDS | p.TARGET_IDS, ids
    # The order of events: the host asks ENABLE (a heartbeat), then commands; the target says
    # ENABLED only after the host's ENABLE; its watchdog's FAULT comes after the last command.
    enable = _first(frames, lambda a, m: a == p.ID_HEARTBEAT and m.mode == p.Mode.ENABLE)
    first_cmd = _first(frames, lambda a, m: a in p.ID_COMMAND)
    enabled = _first(frames, lambda a, m: a == p.ID_STATUS and m.state == p.State.ENABLED)
    fault = _first(
        frames,
        lambda a, m: a == p.ID_STATUS and m.state == p.State.FAULT
        and bool(m.faults & p.Fault.COMMAND_TIMEOUT),
    )
    assert enable < first_cmd and enable < enabled < fault, (enable, first_cmd, enabled, fault)
    # The commands on the wire are the PD's (published over DDS by this test): the efforts of a
    # command it sent, to the wire's 0.001 N·m, in both groups.
    cmds = [(arb, m) for _t, arb, m in frames if arb in p.ID_COMMAND]
    for arb, m in cmds:
        raw = tuple(round(e / 0.001) for e in m.efforts)  # type: ignore[attr-defined]
        k = 3 * m.group  # type: ignore[attr-defined]
        assert any(c[k : k + 3] == raw for c in st["sent"]), (hex(arb), m)
    assert {m.group for _a, m in cmds} == {0, 1}  # type: ignore[attr-defined]
    print(f"candump: {len(rows)} frames, {dict(ids)}")


def test_cansend_malformed_frames_are_counted_and_fault(rig) -> None:  # type: ignore[no-untyped-def]
    st, wait, call, fresh = rig["state"], rig["wait"], rig["call"], rig["fresh_diag"]
    st["hold"] = None  # the test's PD stops; disable first so the target is not left enabled
    assert call(SetBool, "/hexa/hil_bridge/enable", SetBool.Request(data=False)).success
    wait(lambda: fresh().get("target_state") in ("IDLE", "FAULT"), "target disabled")
    # A frame the kernel delivers while the bridge's process is stalled waits in its socket's
    # buffer; one that finds the buffer full is dropped (UML's one slow CPU, on a loaded host:
    # seen). So what is sent again until counted, a few times at most: the count, not the
    # delivery, is this test's business.
    before = int(fresh()["rx_malformed"])
    for _ in range(5):  # a feedback id with the wrong length: malformed for the bridge
        missing = before + 3 - int(fresh()["rx_malformed"])
        if missing <= 0:
            break
        for _ in range(missing):
            subprocess.run(["cansend", "vcan0", "200#01"], check=True)
        try:
            wait(lambda: int(fresh().get("rx_malformed", 0)) >= before + 3, "3 malformed", 10.0)
        except AssertionError:
            continue
    assert int(fresh()["rx_malformed"]) >= before + 3
    # a few bad frames are counted, not a burst (a stall of the bridge's process inside UML can
    # latch TARGET_SILENT meanwhile: not this test's business)
    assert "MALFORMED_BURST" not in fresh()["bridge_faults"]
    # A burst: 40 such frames 2 ms apart (cangen, can-utils) -> MALFORMED_BURST (more than 20
    # in a second); again if too many were dropped
    burst = int(fresh()["rx_malformed"])
    for _ in range(3):
        subprocess.run(
            ["cangen", "vcan0", "-I", "200", "-L", "1", "-D", "01", "-g", "2", "-n", "40"],
            check=True,
        )
        try:
            wait(lambda: "MALFORMED_BURST" in fresh().get("bridge_faults", ""), "the burst", 10.0)
            break
        except AssertionError:
            continue
    d = fresh()
    assert "MALFORMED_BURST" in d["bridge_faults"] and d["commanding"] == "False", d
    assert int(d["rx_malformed"]) > burst + 20, d
    # Enabling is refused until an explicit reset.
    res = call(SetBool, "/hexa/hil_bridge/enable", SetBool.Request(data=True))
    assert not res.success and "reset" in res.message
    assert call(Trigger, "/hexa/hil_bridge/reset", Trigger.Request()).success
    wait(lambda: fresh().get("bridge_faults") == "none", "bridge faults cleared")
