"""The all-in-one runner's host cycle: one thread for bridge, controller and setpoint stream.

Part 1 checks the cycle's order and hand-overs with stand-in nodes (pure logic). Part 2 runs the
real ``all_in_one`` (hil_bridge, controller, ik_service, target_sim in one process) as a user
would, and drives it from this process over DDS: the three streams are still published, the
controller says the host cycle runs it, and a goal is followed and ends. Part 2 is live, so it
checks the wiring and the order of events with generous deadlines: the rates belong to the
benchmarks (``python -m bench.host_cycle``), how well a goal is followed to the lockstep rig
(``hexa_bringup.lockstep``, the golden bags and ``regress``), and a controller FAULT on stale
feedback (a stall of a process on a loaded machine: the right answer to it) is allowed as the
end of a goal, where it is reported as such.
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest

from hexa_kinematics import JOINT_NAMES
from hexa_runtime.host_cycle import HostCycle, HostCycleError

DOMAIN_ID = 20 + (os.getpid() + 43) % 80

# ------------------------------------------------------------------ part 1: order, hand-overs


class FakeBridge:
    """A CycleHardware: logs each call."""

    def __init__(self, log: list[str], rate: float = 500.0, bus_down: bool = False) -> None:
        self.log, self.rate, self.bus_down = log, rate, bus_down
        self.state_hook: Any = None
        self.required_cycle_hz: float | None = None
        self.commands: list[list[float]] = []
        self.overruns = 0

    @property
    def cycle_hz(self) -> float:
        return self.rate

    def cycle_read(self) -> int:
        self.log.append("read")
        if self.bus_down:
            raise OSError("Network is down")
        state = SimpleNamespace(positions=(1.0,) * 6, velocities=(0.5,) * 6)
        self.state_hook(state, 123.25, b"cdr")
        return 7

    def cycle_write(self, now: float, efforts: Any) -> None:
        if efforts is not None:
            self.log.append("apply_command")
            self.commands.append(list(efforts))
        self.log.append("write")
        if self.bus_down:
            raise OSError("Network is down")

    def count_overrun(self) -> None:
        self.overruns += 1


class FakeController:
    """A CycleController."""

    def __init__(self, log: list[str], rate: float = 500.0, fail: bool = False) -> None:
        self.log, self.fail, self.rate = log, fail, rate
        self.loop_scheduling = "not started"
        self.errors: list[str] = []
        self.states: list[tuple[Any, ...]] = []
        self.setpoints: list[tuple[Any, ...]] = []
        self.overruns = 0

    @property
    def rate_hz(self) -> float:
        return self.rate

    def feed_state(self, q: list[float], v: list[float], stamp: float) -> None:
        self.log.append("feed_state")
        self.states.append((q, v, stamp))

    def feed_setpoint(
        self, q: list[float], v: list[float], stamp: float, efforts: list[float] | None = None
    ) -> None:
        self.log.append("feed_setpoint")
        self.setpoints.append((q, v, stamp))

    def step(self, now: float) -> list[float] | None:
        self.log.append("step")
        return None if self.fail else [0.25] * 6

    def count_overrun(self) -> None:
        self.overruns += 1

    def log_error(self, text: str) -> None:
        self.errors.append(text)


class FakeIk:
    """A CycleSetpoints."""

    def __init__(self, log: list[str], rate: float = 500.0) -> None:
        self.log, self.rate = log, rate
        self.fed: list[bytes] = []
        self.missed = 0

    def feed_drive_states(self, data: bytes) -> None:
        self.log.append("ik_feed")
        self.fed.append(data)

    def step(self, now: float, wall_ns: int) -> Any:
        self.log.append("ik_step")
        return SimpleNamespace(angles=(0.1,) * 6, velocity=(0.0,) * 6)

    def count_missed(self, missed: int) -> None:
        self.missed += missed


def test_one_cycle_reads_then_setpoint_then_update_then_writes() -> None:
    log: list[str] = []
    bridge, ctrl, ik = FakeBridge(log), FakeController(log), FakeIk(log)
    cycle = HostCycle(bridge, ctrl, ik)
    cycle.step(10.0, 1_700_000_000_500_000_000)
    assert log == [
        "read", "feed_state", "ik_feed", "ik_step", "feed_setpoint", "step", "apply_command",
        "write",
    ]  # fmt: skip
    assert ctrl.states == [([1.0] * 6, [0.5] * 6, 123.25)]  # the CAN time is the stamp
    assert ik.fed == [b"cdr"]  # ik's FK gets the very bytes the bridge published
    q, v, stamp = ctrl.setpoints[0]
    assert q == [0.1] * 6 and v == [0.0] * 6 and stamp == pytest.approx(1_700_000_000.5)
    assert bridge.commands == [[0.25] * 6]
    assert cycle.frames_read == 7
    assert bridge.required_cycle_hz == 500.0  # the bridge refuses to be reconfigured off it
    cycle.stop()
    assert bridge.state_hook is None  # no hand-over once stopped


def test_a_failed_controller_cycle_hands_no_command_to_the_bridge() -> None:
    log: list[str] = []
    bridge = FakeBridge(log)
    cycle = HostCycle(bridge, FakeController(log, fail=True), None)
    cycle.step(1.0, 1_000_000_000)
    assert "apply_command" not in log and bridge.commands == []
    assert log[-1] == "write"  # the bridge still cycles (heartbeat; the old command ages out)


def test_a_bus_error_is_counted_and_the_rest_of_the_cycle_still_runs() -> None:
    """The controller must go on supervising (and fault on the stale feedback), not freeze."""
    log: list[str] = []
    bridge, ctrl = FakeBridge(log, bus_down=True), FakeController(log)
    cycle = HostCycle(bridge, ctrl, None)
    cycle.step(1.0, 1_000_000_000)
    assert log == ["read", "step", "apply_command", "write"]
    assert (cycle.read_errors, cycle.write_errors) == (1, 1)
    assert any("Network is down" in e for e in ctrl.errors)


def test_a_late_cycle_is_counted_by_every_participant() -> None:
    log: list[str] = []
    bridge, ctrl, ik = FakeBridge(log), FakeController(log), FakeIk(log)
    cycle = HostCycle(bridge, ctrl, ik)
    cycle._count_late(3)  # what run_at_rate calls when it skipped ahead 3 periods
    assert (cycle.overruns, ctrl.overruns, bridge.overruns, ik.missed) == (1, 1, 1, 3)


@pytest.mark.parametrize(
    ("module", "cls", "protocol"),
    [
        ("hexa_hil_bridge.hil_bridge_node", "HilBridgeNode", "CycleHardware"),
        ("hexa_controller.controller_node", "ControllerNode", "CycleController"),
        ("hexa_kinematics.ik_service_node", "IkServiceNode", "CycleSetpoints"),
    ],
)
def test_the_nodes_implement_the_participant_protocols(
    module: str, cls: str, protocol: str
) -> None:
    """Every method and property of the protocol is one of the node class's (the attributes,
    set in ``__init__``, are exercised by part 2)."""
    import importlib

    from hexa_runtime import host_cycle

    node_cls = getattr(importlib.import_module(module), cls)
    proto = getattr(host_cycle, protocol)
    members = [n for n, v in vars(proto).items() if callable(v) or isinstance(v, property)]
    members = [n for n in members if not n.startswith("_")]
    assert len(members) >= 3, members
    assert [n for n in members if not hasattr(node_cls, n)] == []


def test_unequal_rates_are_refused_with_the_rates_named() -> None:
    log: list[str] = []
    with pytest.raises(HostCycleError, match=r"controller rate_hz = 250 Hz.*--separate-loops"):
        HostCycle(FakeBridge(log), FakeController(log, rate=250.0), FakeIk(log))


# ------------------------------------------------------------------ part 2: the real suite


def test_all_in_one_runs_the_suite_on_the_host_cycle(tmp_path: Path) -> None:
    from actionlib_msgs.msg import GoalStatus
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from rosproc import session
    from sensor_msgs.msg import JointState
    from std_srvs.srv import SetBool

    cmd = [sys.executable, "-m", "hexa_bringup.all_in_one", "--channel", f"hc_{os.getpid()}",
           # relaxed supervision for 2 shared cores, as in the other system tests
           "--ros-args", "-p", "diagnostics_period:=0.2", "-p", "feedback_max_age:=0.05",
           "-p", "feedback_stale_cycles:=25"]  # fmt: skip
    with session(tmp_path, {"all_in_one": cmd}, DOMAIN_ID, "host_cycle_test") as c:
        node = c.node
        counts = {"states": 0, "setpoints": 0, "commands": 0}
        diag: dict[str, dict[str, str]] = {}
        status: list[GoalStatus] = []

        def counter(key: str) -> Any:
            return lambda _m: counts.__setitem__(key, counts[key] + 1)

        def on_diag(msg: DiagnosticArray) -> None:
            for s in msg.status:
                diag[s.name] = {kv.key: kv.value for kv in s.values}

        node.create_subscription(JointState, "/hexa/drive_states", counter("states"), 100)
        node.create_subscription(JointState, "/hexa/drive_setpoints", counter("setpoints"), 100)
        node.create_subscription(JointState, "/hexa/drive_commands", counter("commands"), 100)
        node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 20)
        node.create_subscription(GoalStatus, "/hexa/goal_status", status.append, 50)
        pub = node.create_publisher(PoseStamped, "/hexa/goal_pose", 10)
        c.wait(lambda: "loop" in diag.get("hexa/controller", {}), "controller diagnostics", 60)
        assert diag["hexa/controller"]["loop"] == "host_cycle"

        # All three streams are still published (each cycle: the rate is bench.host_cycle's).
        c.wait(lambda: min(counts.values()) > 0, "the three streams")
        for k in counts:
            counts[k] = 0
        c.wait(lambda: min(counts.values()) > 200, "200 of each stream", detail=lambda: counts)

        res = c.call(SetBool, "/hexa/controller/enable", SetBool.Request(data=True))
        assert res.success, res.message
        c.wait(lambda: diag.get("hexa/controller", {}).get("state") == "ENABLED", "ENABLED")
        goal = PoseStamped()
        goal.header.frame_id = "hexa_base"
        goal.pose.position.z = 0.226  # 10 mm above the home height
        goal.pose.orientation.w = 1.0
        c.wait(lambda: pub.get_subscription_count() >= 1, "ik_service subscribed")
        pub.publish(goal)
        ended = (GoalStatus.SUCCEEDED, GoalStatus.ABORTED, GoalStatus.PREEMPTED)
        c.wait(
            lambda: any(s.status in ended for s in status),
            "the goal's end",
            detail=lambda: [(s.status, s.text) for s in status],
        )
        codes = [s.status for s in status]
        assert codes[0] == GoalStatus.ACTIVE and codes.count(GoalStatus.ACTIVE) == 1, codes
        end = next(s for s in status if s.status in ended)
        if end.status == GoalStatus.SUCCEEDED:  # on the drives' word (measured arrival)
            assert end.text.startswith("reached: measured"), end.text
        else:  # only a controller that faulted on stale feedback may end it otherwise
            assert "FAULT" in end.text and "stale" in end.text, end.text
        diag.pop("hexa/controller", None)
        c.wait(lambda: "hexa/controller" in diag, "the controller's diagnostics")
        errs = [float(diag["hexa/controller"][f"following_error_{j}_mrad"]) for j in JOINT_NAMES]
        assert all(math.isfinite(e) for e in errs), errs


def test_without_ik_service_the_host_cycle_controller_takes_setpoints_from_the_topic(
    tmp_path: Path,
) -> None:
    """`--nodes controller,hil_bridge,target_sim`: your own node publishes the setpoints."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rosproc import session
    from sensor_msgs.msg import JointState
    from std_srvs.srv import SetBool

    cmd = [sys.executable, "-m", "hexa_bringup.all_in_one", "--channel", f"hc2_{os.getpid()}",
           "--nodes", "controller,hil_bridge,target_sim",
           "--ros-args", "-p", "diagnostics_period:=0.2", "-p", "feedback_max_age:=0.05",
           "-p", "feedback_stale_cycles:=25"]  # fmt: skip
    with session(tmp_path, {"all_in_one": cmd}, DOMAIN_ID + 1, "host_cycle_sp_test") as c:
        node = c.node
        states: list[JointState] = []
        diag: dict[str, dict[str, str]] = {}

        def on_diag(msg: DiagnosticArray) -> None:
            for s in msg.status:
                diag[s.name] = {kv.key: kv.value for kv in s.values}

        node.create_subscription(JointState, "/hexa/drive_states", states.append, 100)
        node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 20)
        pub = node.create_publisher(JointState, "/hexa/drive_setpoints", 10)
        c.wait(lambda: diag.get("hexa/controller", {}).get("loop") == "host_cycle", "host cycle")
        c.wait(lambda: pub.get_subscription_count() >= 1 and len(states) > 10, "subscribed")
        q0 = list(states[-1].position)
        target = [q + 0.02 for q in q0]  # 20 mrad away on every drive

        def send(q: list[float]) -> None:
            m = JointState()
            m.name, m.position, m.velocity = list(JOINT_NAMES), q, [0.0] * 6
            pub.publish(m)

        send(q0)
        c.spin(0.1)
        res = c.call(SetBool, "/hexa/controller/enable", SetBool.Request(data=True))
        assert res.success, res.message
        end = time.monotonic() + 30.0
        while diag.get("hexa/controller", {}).get("state") != "ENABLED":
            assert time.monotonic() < end, diag.get("hexa/controller")
            send(q0)
            c.spin(0.02)

        def moved() -> list[float]:
            return [b - a for a, b in zip(q0, states[-1].position, strict=True)]

        def there_or_fault() -> bool:
            return all(abs(m - 0.02) < 0.005 for m in moved()) or (
                diag.get("hexa/controller", {}).get("state") == "FAULT"
            )

        # the setpoint topic, at 50 Hz, as your node would, until the drives are there (or a
        # stall faulted the controller, on stale feedback only)
        end = time.monotonic() + 30.0
        while not there_or_fault():
            assert time.monotonic() < end, (moved(), diag.get("hexa/controller"))
            send(target)
            c.spin(0.02)
        d = diag["hexa/controller"]
        assert d["state"] != "FAULT" or "stale" in d["reason"], d
