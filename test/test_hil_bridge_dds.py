"""hil_bridge over real DDS: a helper process runs the node and target_sim; this test is the
outside ROS client (drive commands, drive states, services, diagnostics, raw CAN frames)."""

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
        # ~3,000 frames/s: read from an unspun reader, not with a callback each (rosproc)
        self.rx = self.joint_state_log("/hexa/can/rx", None, CanFrame)
        self.tx = self.joint_state_log("/hexa/can/tx", None, CanFrame)
        self.hold: list[float] | None = None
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


def test_drive_states_at_the_feedback_rate(client: BridgeClient) -> None:
    client.states.clear()
    client.spin(1.0)
    n = len(client.states)
    # The cadence from the states' own stamps (the CAN receive times), not a count per second
    # of wall time: on a loaded machine this process or the helper lags, and a count then
    # measures the machine. One state per 2 ms feedback cycle: most gaps are one cycle.
    assert 100 <= n <= 560, n
    gaps = sorted(
        (b.header.stamp.sec - a.header.stamp.sec)
        + (b.header.stamp.nanosec - a.header.stamp.nanosec) * 1e-9
        for a, b in zip(client.states, client.states[1:], strict=False)
    )
    assert 0.0015 <= gaps[len(gaps) // 2] <= 0.0025, gaps[len(gaps) // 2]
    home = Geometry.default().home_angles
    last = client.states[-1]
    assert list(last.name) == list(JOINT_NAMES)
    assert list(last.position) == pytest.approx(list(home), abs=2 * math.pi / 2**20 * 2)
    stamps = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in client.states]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))
    assert abs(stamps[-1] - time.time()) < 5.0  # CAN receive time, on the ROS (epoch) clock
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


def test_enable_hold_reject_malformed_then_watchdog(client: BridgeClient) -> None:
    res = client.call(Trigger, "/hexa/hil_bridge/reset", Trigger.Request())
    assert res.success, res.message
    client.wait(lambda: client.fresh_diag().get("target_faults") == "none", "REBOOTED acked")
    client.hold = list(client.states[-1].position)
    res = client.call(SetBool, "/hexa/hil_bridge/enable", SetBool.Request(data=True))
    assert res.success, res.message
    client.wait(lambda: client.fresh_diag().get("target_state") == "ENABLED", "target ENABLED")
    client.spin(2.0)
    d = client.fresh_diag()
    assert d["commanding"] == "True" and d["bridge_faults"] == "none", d
    # Diagnostics carry rates and the worst-case bus load: 49.1 % at 500 Hz (docs/protocol.md).
    assert 35.0 < float(d["bus_load_percent"]) < 60.0, d
    assert 0.7 * 6 * 500 < float(d["rx_frames_per_s"]) < 1.3 * 6 * 500, d  # 6 feedback/cycle
    worst = max(
        abs(q - t)
        for s in client.states[-200:]
        for q, t in zip(s.position, client.hold, strict=True)
    )
    assert math.degrees(worst) < 0.2, math.degrees(worst)
    # Malformed commands are rejected with a reason and counted; they never reach the target.
    before = int(d["commands_rejected"])
    hold, client.hold = client.hold, None
    client.command(["drive_a1"], [1.0])
    client.command(list(JOINT_NAMES), [math.nan] * 6)
    client.command(list(JOINT_NAMES), [100.0] * 6)
    client.command(list(JOINT_NAMES)[::-1] + ["extra"], [0.0] * 7)
    client.wait(
        lambda: int(client.fresh_diag().get("commands_rejected", before)) >= before + 4,
        "4 rejected commands",
    )
    # With no valid command the bridge stops commanding and the target's watchdog brakes.
    client.wait(lambda: client.fresh_diag().get("target_state") == "FAULT", "target FAULT", 3.0)
    assert "COMMAND_TIMEOUT" in client.diag["target_faults"]
    flags = [p.AxisFlag(0)]  # brake flags are not on ROS topics; the positions must stand still
    q1 = list(client.states[-1].position)
    client.spin(0.3)
    q2 = list(client.states[-1].position)
    assert max(abs(a - b) for a, b in zip(q1, q2, strict=True)) < math.radians(0.01), flags
    assert max(abs(a - b) for a, b in zip(q2, hold, strict=True)) < math.radians(0.5)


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
