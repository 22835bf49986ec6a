"""hil_bridge over real DDS: a helper process runs the node and target_sim; this test is the
outside ROS client (drive commands, drive states, services, diagnostics, raw CAN frames).

Live, over DDS, between processes that share the machine with whatever else runs: so these
tests check the wiring and the order of events (what reaches the bus, what the target's own
frames say, what is counted), with generous deadlines, never how fast or how well. The outcomes
in time (a state every 2 ms, held within 0.2 deg, the bus load, the watchdog's 0.1 s) are
measured on the simulated clock (src/hexa_hil_bridge/test/test_bridge_lockstep.py): in this
test's closed loop (its PD, in this process, at normal priority) a stall of this process trips
the target's watchdog, which is right, and no measure of the bridge.
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rosproc import Client, session
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from hexa_hil_bridge import protocol as p
from hexa_kinematics import JOINT_NAMES, Geometry
from hexa_msgs_py.msg import CanFrame

HELPER = Path(__file__).resolve().parent / "helpers" / "bridge_with_sim.py"
DOMAIN_ID = 20 + (os.getpid() + 37) % 80
CHANNEL = f"hexa_dds_{os.getpid()}"  # the bridge's hexa_ipc channel
KP, KD = 160.0, 4.3  # PD for the default simulated drive (see test_bridge_with_target.py)


class BridgeClient(Client):
    def __init__(self, base: Client) -> None:
        super().__init__(base.node, base.executor, base.procs, base.logs)
        node = self.node
        self.states: list[JointState] = []
        self.diag: dict[str, str] = {}
        # ~3,000 frames/s: read from an unspun reader, not with a callback each (rosproc); the
        # tests read the target's status frames from it, every one: 10 s of them may wait
        self.rx = self.joint_state_log("/hexa/can/rx", None, CanFrame, depth=30_000)
        self.tx = self.joint_state_log("/hexa/can/tx", None, CanFrame, depth=10_000)
        self.hold: list[float] | None = None
        #: the efforts of every command the PD sent, in the wire's units (0.001 N·m)
        self.sent: set[tuple[int, ...]] = set()
        self.pub = node.create_publisher(JointState, "/hexa/drive_commands", 10)
        node.create_subscription(JointState, "/hexa/drive_states", self._on_state, 50)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)

    def _on_state(self, msg: JointState) -> None:
        self.states.append(msg)
        if self.hold is not None:
            eff = [
                max(-9.0, min(9.0, KP * (t - q) - KD * v))
                for t, q, v in zip(self.hold, msg.position, msg.velocity, strict=True)
            ]
            self.command(list(msg.name), eff)
            self.sent.add(tuple(round(e / 0.001) for e in eff))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == "hexa/hil_bridge":
                self.diag = {kv.key: kv.value for kv in st.values}

    def command(self, names: list[str], efforts: list[float]) -> None:
        msg = JointState()
        msg.name = names
        msg.effort = efforts
        self.pub.publish(msg)

    def fresh_diag(self) -> dict[str, str]:
        self.diag = {}
        self.wait(lambda: bool(self.diag), "diagnostics")
        return self.diag


@pytest.fixture(scope="module")
def client(tmp_path_factory):  # type: ignore[no-untyped-def]
    cmd = [
        sys.executable,
        str(HELPER),
        "--max-seconds",
        "240",
        "--publish-can-frames",
        "--channel",
        CHANNEL,
    ]
    with session(
        tmp_path_factory.mktemp("hil_bridge_dds"),
        {"bridge+target": cmd},
        DOMAIN_ID,
        "hil_bridge_test_client",
    ) as base:
        c = BridgeClient(base)
        c.wait(lambda: len(c.states) > 10, "first drive states")
        yield c


def test_drive_states_arrive_in_order_stamped_with_the_receive_time(client: BridgeClient) -> None:
    client.states.clear()
    client.wait(lambda: len(client.states) > 100, "100 drive states")
    home = Geometry.default().home_angles
    last = client.states[-1]
    assert list(last.name) == list(JOINT_NAMES)
    assert list(last.position) == pytest.approx(list(home), abs=2 * math.pi / 2**20 * 2)
    # stamped with each set's CAN receive time: one per set, in order, on the ROS (epoch) clock
    # (the bound tells the clocks apart: the monotonic one is this machine's uptime)
    stamps = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in client.states]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))
    assert abs(stamps[-1] - time.time()) < 60.0
    assert all(math.isfinite(e) for e in last.effort)  # applied effort reported at 25 Hz


def test_raw_can_frames_are_published(client: BridgeClient) -> None:
    client.rx.clear()
    client.tx.clear()
    client.spin(0.5)
    rx_ids = {f.id for f in client.rx}
    assert set(p.ID_FEEDBACK) <= rx_ids and p.ID_STATUS in rx_ids
    assert all(f.is_rx and not f.is_extended and f.dlc == len(f.data) for f in client.rx)
    assert p.ID_HEARTBEAT in {f.id for f in client.tx}
    assert not any(f.is_rx for f in client.tx)
    # header.frame_id: the CAN channel, as ROS 2 socketcan drivers do
    assert {f.header.frame_id for f in client.rx[:] + client.tx[:]} == {CHANNEL}


def _stamp(msg: CanFrame | JointState) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _status(frames: list[CanFrame]) -> list[tuple[float, p.Status]]:
    """The TARGET_STATUS frames among ``frames``, decoded, with their receive stamps."""
    return [
        (_stamp(f), p.decode(f.id, bytes(f.data)))  # type: ignore[misc]
        for f in frames
        if f.id == p.ID_STATUS
    ]


def _commands(client: BridgeClient) -> list[tuple[p.Command, bool]]:
    """The HOST_CMD frames on /hexa/can/tx, decoded, each with whether its three efforts are
    those of a command this test's PD published (to the wire's 0.001 N·m)."""
    out = []
    for f in client.tx[:]:
        if f.id in p.ID_COMMAND:
            cmd = p.decode(f.id, bytes(f.data))
            assert isinstance(cmd, p.Command)
            raw, k = tuple(round(e / 0.001) for e in cmd.efforts), 3 * cmd.group
            out.append((cmd, any(c[k : k + 3] == raw for c in client.sent)))
    return out


def test_enable_commands_reach_the_bus_then_malformed_are_refused_and_the_watchdog_brakes(
    client: BridgeClient,
) -> None:
    """The sequence, from the bus's own frames: reset, enable, the target ENABLED, this test's
    commands on the wire, malformed ones refused and counted, then no command and the target's
    watchdog braking. (Timings and the hold: test_bridge_lockstep.py.)"""
    res = client.call(Trigger, "/hexa/hil_bridge/reset", Trigger.Request())
    assert res.success, res.message
    client.wait(lambda: client.fresh_diag().get("target_faults") == "none", "REBOOTED acked")
    client.rx.clear()
    client.tx.clear()
    client.sent.clear()
    client.hold = list(client.states[-1].position)
    res = client.call(SetBool, "/hexa/hil_bridge/enable", SetBool.Request(data=True))
    assert res.success, res.message
    # The target's own status frames (every one, not a diagnostics sample) say ENABLED ...
    client.wait(
        lambda: any(s.state == p.State.ENABLED for _, s in _status(client.rx[:])),
        "a TARGET_STATUS frame saying ENABLED",
    )
    # ... and the bridge puts this test's commands on the bus: HOST_CMD frames whose efforts are
    # those of a command the PD published (to the wire's 0.001 N·m), both groups.

    def on_the_wire() -> set[int]:
        return {cmd.group for cmd, pd in _commands(client) if pd}

    client.wait(lambda: on_the_wire() == {0, 1}, "this test's commands on the bus")
    # Malformed commands are rejected with a reason and counted; they never reach the target.
    before = int(client.fresh_diag()["commands_rejected"])
    client.hold = None
    client.tx.clear()
    client.command(["drive_a1"], [1.0])
    client.command(list(JOINT_NAMES), [math.nan] * 6)
    client.command(list(JOINT_NAMES), [100.0] * 6)
    client.command(list(JOINT_NAMES)[::-1] + ["extra"], [0.0] * 7)
    client.wait(
        lambda: int(client.fresh_diag().get("commands_rejected", before)) >= before + 4,
        "4 rejected commands",
    )
    # With no valid command the bridge stops commanding and the target's watchdog brakes: a
    # status frame says FAULT with COMMAND_TIMEOUT (if a stall of this process tripped it
    # before, that frame is there already: the same fault, as it should be). A stall of the
    # bridge's own process is answered first by the bridge (TARGET_SILENT: it asks DISABLE),
    # and the target leaves ENABLED for IDLE instead: also right, and named.
    def left_enabled() -> bool:
        d = client.fresh_diag()
        return d.get("target_state") in ("FAULT", "IDLE") and d.get("commanding") == "False"

    client.wait(left_enabled, "the target out of ENABLED", detail=lambda: client.diag)
    d = client.diag
    if d["target_state"] == "FAULT":
        assert "COMMAND_TIMEOUT" in d["target_faults"], d
    else:
        assert d["bridge_faults"] != "none" and d["mode_request"] == "DISABLE", d
    said = _status(client.rx[:])
    on = next(i for i, (_t, s) in enumerate(said) if s.state == p.State.ENABLED)
    off = next((t, s) for t, s in said[on:] if s.state != p.State.ENABLED)
    assert off[1].state in (p.State.FAULT, p.State.IDLE), off
    assert off[1].state != p.State.FAULT or off[1].faults & p.Fault.COMMAND_TIMEOUT, off
    # every command frame since is one the PD sent (the last, until it aged out): none of the
    # malformed ones reached the bus
    assert all(pd for _cmd, pd in _commands(client)), [c for c, pd in _commands(client) if not pd]
    # Braked: the positions stand still, in the states received from 0.1 s after it left
    # ENABLED on (by their stamps, the bus's receive times, whenever this process gets to them).
    t_fault = off[0]
    client.wait(lambda: _stamp(client.states[-1]) > t_fault + 0.1, "a state after the fault")
    first = client.states[-1]
    client.wait(lambda: _stamp(client.states[-1]) > _stamp(first) + 0.3, "0.3 s of states more")
    q1, q2 = first.position, client.states[-1].position
    assert max(abs(a - b) for a, b in zip(q1, q2, strict=True)) < math.radians(0.01), (q1, q2)


def test_estop_latches_until_reset(client: BridgeClient) -> None:
    res = client.call(Trigger, "/hexa/hil_bridge/estop", Trigger.Request())
    assert res.success, res.message
    client.wait(lambda: client.fresh_diag().get("target_state") == "ESTOP", "target ESTOP")
    res = client.call(SetBool, "/hexa/hil_bridge/enable", SetBool.Request(data=True))
    client.spin(0.3)
    assert client.fresh_diag()["target_state"] == "ESTOP"
    res = client.call(Trigger, "/hexa/hil_bridge/reset", Trigger.Request())
    assert res.success
    client.wait(lambda: client.fresh_diag().get("target_state") == "IDLE", "target IDLE")
