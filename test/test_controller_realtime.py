"""Controller + bridge + target_sim in real time, as separate processes over DDS.

One helper process runs hil_bridge, with the C target in a process of its own on a ``hexa_ipc``
channel (as the demo runs it); the controller node runs in another process; this test is one more,
publishing stamped drive setpoints like the IK node does and watching /hexa/drive_commands and
/diagnostics.

Four processes (three of them Python at 500 Hz) share two cores here, and this machine's kind
was seen delivering drive states 50-100 ms late at p99 in its slow phase. This test is about
behaviour (enable, follow, disable to zero, a refused enable), so the timing supervision of the
rig is relaxed to stalls of a few hundred ms (feedback age, stale cycles, the target's command
watchdog, the bridge's silence); how fast the loop is belongs to the benchmarks
(``python -m bench.controller_loop``, ``python -m bench.host_cycle``), and how well it follows
to the lockstep tests (src/hexa_controller/test/test_closed_loop.py, the golden bags). So the
ramp is checked for the wiring (the drives go where the stamped setpoints say), not its error,
and a stall longer than the relaxed supervision may still refuse an enable or fault the loop:
the right answers to it, which the test names and takes (it tries the enable again), instead
of failing.
"""

from __future__ import annotations

import bisect
import math
import os
import statistics
import sys
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, QoSProfile
from rosproc import Client, session
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from hexa_kinematics import JOINT_NAMES

HELPER = Path(__file__).resolve().parent / "helpers" / "bridge_with_sim.py"
DOMAIN_ID = 20 + (os.getpid() + 61) % 80


class Rig(Client):
    def __init__(self, base: Client) -> None:
        super().__init__(base.node, base.executor, base.procs, base.logs)
        node = self.node
        self.ex = self.executor
        self.commands = self.joint_state_log("/hexa/drive_commands", None)
        self.states = self.joint_state_log("/hexa/drive_states", None)
        self.diag: dict[str, dict[str, str]] = {}
        self.pub = node.create_publisher(JointState, "/hexa/drive_setpoints", 10)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        #: the controller's "STATE: reason" on every change, as published (transient local)
        self.transitions: list[str] = []
        latched = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(
            String, "/hexa/controller/state", lambda m: self.transitions.append(m.data), latched
        )

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            self.diag[s.name] = {kv.key: kv.value for kv in s.values}

    def state_of(self, name: str) -> str:
        return self.diag.get(name, {}).get("state", self.diag.get(name, {}).get("target_state", ""))

    def publish_setpoint(self, q: list[float], v: list[float], stamp: float | None = None) -> None:
        """``stamp``: epoch s the setpoint is for (the drive states' clock); None: unstamped."""
        m = JointState()
        if stamp is not None:
            m.header.stamp.sec = int(stamp)
            m.header.stamp.nanosec = int((stamp - int(stamp)) * 1e9)
        m.name = list(JOINT_NAMES)
        m.position = q
        m.velocity = v
        self.pub.publish(m)


@pytest.fixture(scope="module")
def rig(tmp_path_factory):  # type: ignore[no-untyped-def]
    cmds = {
        "bridge+target": [
            sys.executable,
            str(HELPER),
            "--max-seconds",
            "180",
            "--channel",
            f"hexa_ctrl_{os.getpid()}",
            "--command-timeout",
            "0.3",
            "--silent-cycles",
            "100",
        ],
        "controller": [
            sys.executable,
            "-m",
            "hexa_controller.controller_node",
            "--ros-args",
            "-p",
            "diagnostics_period:=0.2",
            # Relaxed for 2 shared cores (see the module's docstring): the feedback's age counts
            # from its CAN stamp, so the bridge process's delays count too.
            "-p",
            "feedback_max_age:=0.2",
            "-p",
            "feedback_stale_cycles:=150",
            "-p",
            "setpoint_max_age:=0.2",
            "-p",
            "enable_timeout:=2.0",
        ],
    }
    with session(
        tmp_path_factory.mktemp("controller_rt"), cmds, DOMAIN_ID, "controller_rt_test"
    ) as base:
        r = Rig(base)
        r.wait(lambda: len(r.states) > 10 and len(r.commands) > 10, "states and commands")
        yield r


def test_disabled_controller_commands_zero(rig: Rig) -> None:
    rig.commands.clear()
    # 200 commands: 0.4 s at 500 Hz; how long they take depends on the machine's load (a
    # loaded CI run delivered 172 in 1 s), which is the benchmarks' business, not this test's
    end = time.monotonic() + 10.0
    while len(rig.commands) <= 200 and time.monotonic() < end:
        rig.spin_once()
    assert len(rig.commands) > 200, len(rig.commands)
    assert all(e == 0.0 for c in rig.commands for e in c.effort)


def _stamp_age_p50(rig: Rig) -> float:
    """The controller's median drive-state age (s) in its last diagnostics; -1: none yet."""
    value = rig.diag.get("hexa/controller", {}).get("feedback_stamp_age_p50_us", "-1")
    return float(value) * 1e-6 if float(value) >= 0 else -1.0


def _disabled(rig: Rig) -> None:
    """The controller DISABLED, whatever the test before left (a FAULT on a loaded machine)."""
    state = lambda: rig.diag.get("hexa/controller", {}).get("state")  # noqa: E731
    rig.wait(lambda: state() is not None, "controller diagnostics")
    if state() in ("FAULT", "ESTOP"):
        rig.call(Trigger, "/hexa/controller/reset", Trigger.Request())
    elif state() in ("ENABLED", "ENABLING"):  # a test before failed while enabled
        rig.call(SetBool, "/hexa/controller/enable", SetBool.Request(data=False))
    rig.wait(lambda: state() == "DISABLED", "DISABLED first")


def _enable(rig: Rig, q0: list[float]) -> None:
    """Enable, holding ``q0``; a refusal for stale feedback (a stall) is tried again."""
    for _ in range(5):
        rig.publish_setpoint(q0, [0.0] * 6)
        res = rig.call(SetBool, "/hexa/controller/enable", SetBool.Request(data=True))
        if res.success:
            return
        assert "no fresh feedback" in res.message, res.message  # the one refusal a stall makes
        _disabled(rig)
    raise AssertionError(f"the enable was refused 5 times: {res.message}")


def _stalled(rig: Rig) -> str:
    """The controller's FAULT reason if it faulted on a stall (stale feedback), else ''."""
    d = rig.diag.get("hexa/controller", {})
    return d.get("reason", "") if d.get("state") == "FAULT" else ""


def test_hold_then_follow_a_ramp(rig: Rig) -> None:
    _disabled(rig)
    # The controller must have discovered this test's setpoint publisher (seen to take > 1 s on
    # a fresh machine), or it holds its position while the test believes it sends a ramp.
    rig.wait(lambda: rig.pub.get_subscription_count() >= 1, "the controller subscribed")
    # ... and receive fresh drive states (one full-suite run here refused the enable with "no
    # fresh feedback within 2 s": the bridge's states had not reached it yet, or were late)
    rig.wait(lambda: 0 <= _stamp_age_p50(rig) < 0.2, "fresh drive states at the controller",
             detail=lambda: rig.diag.get("hexa/controller"))  # fmt: skip
    q0 = list(rig.states[-1].position)
    _enable(rig, q0)
    # (the controller's every change: a diagnostics sample can miss a brief ENABLED)
    rig.wait(
        lambda: any(t.startswith("ENABLED") for t in rig.transitions),
        "controller ENABLED",
        detail=lambda: (rig.transitions, rig.diag.get("hexa/hil_bridge")),
    )
    rig.wait(
        lambda: rig.diag.get("hexa/hil_bridge", {}).get("mode_request") == "ENABLE"
        or bool(_stalled(rig)),
        "the controller enabled the bridge",
        detail=lambda: {n: rig.diag.get(n) for n in ("hexa/controller", "hexa/hil_bridge")},
    )
    # Hold for 1 s, then a ramp of 0.2 rad/s on every drive for 2 s, stamped with the time it
    # is for, at 100 Hz (the controller takes the setpoint at each feedback's time from the
    # stamp and the velocity, as it does the IK node's 500 Hz stream; 100 Hz keeps this
    # process's share of the two cores small).
    rate = 0.2
    t0 = time.monotonic()
    t0_epoch = time.time()  # drive states are stamped with the CAN receive time (epoch)
    sent_log: list[tuple[float, list[float], float]] = []  # (stamp, setpoint, velocity)
    while (t := time.monotonic() - t0) < 3.0:
        now = time.time()
        v = rate if t > 1.0 else 0.0
        target = [q + rate * max(0.0, t - 1.0) for q in q0]
        sent_log.append((now, target, v))
        rig.publish_setpoint(target, [v] * 6, stamp=now)
        end = time.monotonic() + 0.01
        while time.monotonic() < end:
            rig.spin_once(0.005)
    rig.spin(0.2)
    # From 0.6 s into the ramp (on a fresh clone the drives were seen starting it ~0.14 s late,
    # then catching up). Each measured state against the setpoint the controller had for it:
    # the last one sent before the state's stamp, moved on by its velocity to that stamp (as
    # the controller aligns it, within setpoint_max_age); when this process stalls longer the
    # controller holds, which is right.
    errs = []
    times = [t for t, _, _ in sent_log]
    for st in rig.states:
        stamp = st.header.stamp.sec + st.header.stamp.nanosec * 1e-9
        k = bisect.bisect_right(times, stamp) - 1
        if 1.6 < stamp - t0_epoch < 3.0 and k >= 0:
            t_k, sp, v = sent_log[k]
            shift = stamp - t_k if stamp - t_k <= 0.2 else 0.0
            errs.append(max(abs(a - (b + v * shift)) for a, b in zip(st.position, sp, strict=True)))
    assert errs, (len(errs), len(sent_log))
    # How well it followed is printed, not asserted (lockstep measures it; here it is the
    # machine's speed): printed for the record.
    print(f"ramp: following error p50 {math.degrees(statistics.median(errs)):.3f} deg, "
          f"max {math.degrees(max(errs)):.3f} deg; controller: {rig.transitions}")  # fmt: skip
    # The wiring: the drives went where the stamped ramp said, 0.4 rad on each (more than half
    # of it by the end), unless a stall faulted the loop on the way, on stale feedback.
    rig.diag.pop("hexa/controller", None)
    rig.wait(lambda: "hexa/controller" in rig.diag, "the controller's diagnostics")
    stalled = _stalled(rig)
    moved = [b - a for a, b in zip(q0, rig.states[-1].position, strict=True)]
    if stalled:
        assert "stale" in stalled, (stalled, rig.transitions)
        rig.call(Trigger, "/hexa/controller/reset", Trigger.Request())
    else:
        assert all(0.2 < m < 0.45 for m in moved), (moved, rig.transitions)
        assert rig.diag["hexa/controller"]["state"] == "ENABLED", rig.transitions
        # Disable: commands go back to exactly zero and stay there.
        res = rig.call(SetBool, "/hexa/controller/enable", SetBool.Request(data=False))
        assert res.success, res.message
    rig.wait(lambda: rig.diag.get("hexa/controller", {}).get("state") == "DISABLED", "DISABLED")
    rig.commands.clear()
    end = time.monotonic() + 0.5
    while time.monotonic() < end:
        rig.spin_once()
    assert rig.commands and all(e == 0.0 for c in rig.commands for e in c.effort)
    assert rig.diag["hexa/controller"]["nonzero_while_disabled"] == "0"


def test_a_refused_enable_leaves_the_target_disabled(rig: Rig) -> None:
    """Issue 13: the controller refuses the enable (the setpoint is 0.3 rad from the position),
    and says so in the answer; the bridge is never enabled, so the target does not go ENABLED
    (brake released, zero torque) under a controller that does not command it."""
    rig.wait(lambda: rig.pub.get_subscription_count() >= 1, "the controller subscribed")
    _disabled(rig)
    q0 = list(rig.states[-1].position)
    far = [q + 0.3 for q in q0]
    for _ in range(20):
        rig.publish_setpoint(far, [0.0] * 6)
        rig.spin(0.01)
    # The answer comes with the outcome; the far setpoint goes on meanwhile (a stale one
    # would be no setpoint, and the controller would enable holding the measured position).
    client = rig.node.create_client(SetBool, "/hexa/controller/enable")
    rig.wait(lambda: client.wait_for_service(timeout_sec=0.0), "the enable service")
    future = client.call_async(SetBool.Request(data=True))
    end = time.monotonic() + 10.0
    while not future.done():
        assert time.monotonic() < end, "no answer from the enable service"
        rig.publish_setpoint(far, [0.0] * 6)
        rig.spin(0.01)
    res = future.result()
    assert not res.success and "enable refused" in res.message, res.message  # the outcome
    end = time.monotonic() + 3.0
    while time.monotonic() < end:
        rig.publish_setpoint(far, [0.0] * 6)
        rig.spin(0.01)
    assert rig.diag["hexa/controller"]["state"] != "ENABLED", rig.diag["hexa/controller"]
    rig.diag.pop("hexa/hil_bridge", None)  # a fresh report (diagnostics every 0.2 s)
    rig.wait(lambda: "hexa/hil_bridge" in rig.diag, "the bridge's diagnostics")
    bridge = rig.diag["hexa/hil_bridge"]
    assert bridge["target_state"] in ("IDLE", "FAULT", "ESTOP"), bridge
    assert bridge["mode_request"] != "ENABLE", bridge
