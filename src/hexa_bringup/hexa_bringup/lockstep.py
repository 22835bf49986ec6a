"""The whole HIL loop in lockstep, without ROS and without the wall clock (deterministic).

:class:`LockstepRig` wires the suite's ROS-free cores exactly as the nodes wire them, on a
python-can ``virtual`` bus: :class:`~hexa_kinematics.goal_stream.GoalStream` (ik_service),
:class:`~hexa_controller.supervisor.Controller` (controller),
:class:`~hexa_hil_bridge.bridge_core.BridgeCore` (hil_bridge) and the simulated C2000 target,
stepped at the control rate on a simulated clock. The target is the C firmware and plant
(``firmware_c/``) through ctypes, :class:`~hexa_hil_bridge.c_target.CFirmware`, one
``step()`` per cycle (:class:`~hexa_hil_bridge.target_sim.TargetSim` with ``impl="c"``);
``impl="python"`` runs the Python firmware instead, the C one's test oracle, which gives
the same frames bit for bit. One cycle at time ``t``:

1. the target runs its cycle (applies the last commands, advances the plant, sends feedback);
2. the host decodes every received frame (``/hexa/can/rx``); a complete feedback set is a new
   drive state (``/hexa/drive_states``, stamped ``t``);
3. the IK core ticks (``/hexa/drive_setpoints``); goal statuses on ``/hexa/goal_status`` as
   ik_service publishes them with ``confirm_arrival`` (:class:`~hexa_kinematics.goal_outcome.
   MeasuredGoals`: a goal SUCCEEDS on the FK of a drive state within the tolerance);
4. the controller computes the efforts from this cycle's setpoint and the newest state
   (``/hexa/drive_commands``; a change of its state on ``/hexa/controller/state``);
5. the host sends its frames (``/hexa/can/tx``).

With a :class:`BagSink` every one of those messages is written to MCAP with ``log_time`` =
``publish_time`` = the simulated time, as the nodes would publish them; goals are written on
their goal topics when they are given, and controller requests on ``/hexa/controller/requests``.
That is how the golden bags of ``regress`` are made: inputs and outputs of every stage at exact,
reproducible times.
"""

from __future__ import annotations

import itertools
import json
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import numpy as np

from hexa_controller.config import ControllerConfig
from hexa_controller.supervisor import Commands, Controller, ControllerState, DriveStates, Setpoints
from hexa_hil_bridge import protocol as p
from hexa_hil_bridge.bridge_core import JOINT_NAMES, BridgeCore, DriveState
from hexa_hil_bridge.target_sim import IMPLS, TargetConfig, TargetSim
from hexa_kinematics import Geometry
from hexa_kinematics.dynamics import DynamicsModel
from hexa_kinematics.dynamics.feasibility import TorqueCheck
from hexa_kinematics.goal_outcome import MeasuredGoals
from hexa_kinematics.goal_stream import GoalEvent, GoalStream, Waypoint
from hexa_kinematics.motion import MotionLimits
from hexa_recording.can_record import CANFRAME_TYPE, TOPIC_RX, TOPIC_TX, canframe_cdr
from hexa_recording.mcap_writer import McapBagWriter

from . import msgs
from .scenario import Step

#: Simulated time of cycle 0 (s since the epoch, as stamps): a fixed origin keeps bags identical.
T_ORIGIN = 1_000_000.0
REQUESTS_TOPIC = "/hexa/controller/requests"
STATE_TOPIC = "/hexa/controller/state"

TOPIC_TYPES: dict[str, str] = {
    "/hexa/goal_pose": "geometry_msgs/msg/PoseStamped",
    "/hexa/goal_path": "nav_msgs/msg/Path",
    "/hexa/goal_trajectory": "nav_msgs/msg/Path",
    "/hexa/goal_status": "actionlib_msgs/msg/GoalStatus",
    "/hexa/drive_setpoints": "sensor_msgs/msg/JointState",
    "/hexa/drive_states": "sensor_msgs/msg/JointState",
    "/hexa/drive_commands": "sensor_msgs/msg/JointState",
    "/hexa/platform_pose": "geometry_msgs/msg/PoseStamped",
    REQUESTS_TOPIC: "std_msgs/msg/String",
    STATE_TOPIC: "std_msgs/msg/String",
    TOPIC_RX: CANFRAME_TYPE,
    TOPIC_TX: CANFRAME_TYPE,
}

_channels = itertools.count()


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def stamp_s(t: float) -> float:
    """``t`` as the controller reads it back from a header stamp (sec + nanosec·1e-9), so that
    regress, which reads the stamps from the bag, computes exactly what the rig did."""
    sec, nsec = divmod(_ns(t), 1_000_000_000)
    return sec + nsec * 1e-9


class BagSink:
    """Writes the rig's messages into one MCAP file (``directory/<stem>_0.mcap``).

    The writer's clock (chunk flushes, at least every second) is the simulated time of the
    messages, not the wall clock: the file, not only its messages, is then the same on every
    run (with the wall clock the chunk boundaries followed the speed of the machine)."""

    def __init__(self, directory: str | Path, stem: str, run_metadata: Mapping[str, str]) -> None:
        self._now = 0.0  #: simulated time of the message being written (s since T_ORIGIN)
        self.writer = McapBagWriter(
            directory, stem, run_metadata=run_metadata, clock=lambda: self._now
        )
        for topic, type_name in TOPIC_TYPES.items():
            self.writer.add_topic(topic, type_name)
        self.writer.start()
        self.path = self.writer.current_file
        self.counts: dict[str, int] = {}

    def write(self, topic: str, cdr: bytes, t: float) -> None:
        n = _ns(t)
        self._now = t - T_ORIGIN
        self.writer.write(topic, cdr, n, n)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def close(self) -> None:
        self.writer.close()


@dataclass
class CycleLog:
    """What the rig keeps of every cycle (for the demo's summary and tests)."""

    t: list[float]
    setpoints: list[tuple[float, ...]]
    positions: list[tuple[float, ...]]
    efforts: list[tuple[float, ...]]
    states: list[str]

    @staticmethod
    def empty() -> CycleLog:
        return CycleLog([], [], [], [], [])


class LockstepRig:
    """The whole loop on a simulated clock (see the module). ``impl``: the target's firmware,
    ``"c"`` (the C firmware through ctypes, default) or ``"python"`` (TargetSim, the oracle)."""

    def __init__(
        self,
        *,
        geometry: Geometry | None = None,
        limits: MotionLimits | None = None,
        controller: ControllerConfig | None = None,
        target: TargetConfig | None = None,
        sink: BagSink | None = None,
        keep_log: bool = True,
        impl: str = "c",
        dynamics: DynamicsModel | None = None,
    ) -> None:
        if impl not in IMPLS:
            raise ValueError(f"lockstep: impl must be one of {IMPLS}, got {impl!r}")
        self.impl = impl
        self.geometry = geometry or Geometry.default()
        self.controller_config = controller or ControllerConfig()
        self.rate = float(self.controller_config.rate_hz)
        self.dt = 1.0 / self.rate
        ch = f"hexa_lockstep_{os.getpid()}_{next(_channels)}"
        self.bus_host = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
        self.bus_target = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
        self.sim = TargetSim(self.bus_target, target or TargetConfig(), impl=impl)
        self.bridge = BridgeCore()
        self.bridge.activate()
        self.ctrl = Controller(self.controller_config)
        #: the IK core's dynamics (its payload belief): efforts in every setpoint and the torque
        #: check of every plan; None: positions and velocities only
        self.dynamics = dynamics
        torque = None if dynamics is None else TorqueCheck.of(dynamics)
        self.goals = GoalStream(self.geometry, limits or MotionLimits(), self.rate, torque=torque)
        self.measured = MeasuredGoals(self.goals, self.geometry)
        self._controller_text = ""
        self.sink = sink
        self.t = T_ORIGIN
        self.cycles = 0
        self.state: DriveState | None = None
        self.events: list[tuple[float, GoalEvent]] = []
        self.log = CycleLog.empty() if keep_log else None
        self.last: Commands | None = None
        self.steps_from = 0  #: index into ``log`` where the scenario steps began

    def close(self) -> None:
        self.bus_host.shutdown()
        self.bus_target.shutdown()
        if self.sink is not None:
            self.sink.close()

    # ------------------------------------------------------------------ one cycle
    def step(self) -> Commands:
        t, sink = self.t, self.sink
        self.sim.step()
        while (m := self.bus_host.recv(0.0)) is not None:
            data = bytes(m.data)
            if sink is not None:
                sink.write(
                    TOPIC_RX,
                    canframe_cdr(_ns(t), m.arbitration_id, data, is_rx=True, is_error=False),
                    t,
                )
            s = self.bridge.on_frame(m.arbitration_id, data, t, is_error=m.is_error_frame)
            if s is not None:
                self.state = s
                if sink is not None:
                    sink.write(
                        "/hexa/drive_states",
                        msgs.joint_state(t, s.positions, s.velocities, s.efforts),
                        t,
                    )
                self._publish(self.measured.drive_state(s.positions, t))
        sp = self.goals.tick(t)
        if sink is not None:
            sink.write(
                "/hexa/drive_setpoints", msgs.joint_state(t, sp.angles, sp.velocity, sp.effort), t
            )
        self._goal_events(sp.events)
        self._publish(self.measured.check(t))
        st = self.state
        states = (
            None
            if st is None
            else DriveStates(st.positions, st.velocities, t - st.stamp, stamp_s(st.stamp))
        )
        setpoints = Setpoints(sp.angles, sp.velocity, None, 0.0, stamp_s(t), sp.effort or None)
        cmd = self.ctrl.update(setpoints, states, self.dt)
        self.last = cmd
        if sink is not None:
            sink.write("/hexa/drive_commands", msgs.joint_state(t, (), (), cmd.efforts), t)
        self._controller_changed(t)
        self.bridge.set_command(cmd.efforts, t)
        for arbitration_id, data in self.bridge.cycle(t):
            self.bus_host.send(
                can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)
            )
            if sink is not None:
                sink.write(TOPIC_TX, canframe_cdr(_ns(t), arbitration_id, data, is_rx=False), t)
        if self.log is not None and st is not None:
            self.log.t.append(t - T_ORIGIN)
            self.log.setpoints.append(sp.angles)
            self.log.positions.append(st.positions)
            self.log.efforts.append(cmd.efforts)
            self.log.states.append(cmd.state.name)
        self.cycles += 1
        self.t = T_ORIGIN + self.cycles * self.dt
        return cmd

    def _controller_changed(self, t: float) -> None:
        """The controller's state as its node publishes it (on a change), and what it ends."""
        text = f"{self.ctrl.state.name}: {self.ctrl.reason}"
        if text == self._controller_text:
            return
        self._controller_text = text
        if self.sink is not None:
            self.sink.write(STATE_TOPIC, msgs.string(text), t)
        self._publish(self.measured.controller(text, t))

    def _goal_events(self, events: Sequence[GoalEvent]) -> None:
        self._publish(self.measured.events(events, self.t))

    def _publish(self, events: Sequence[GoalEvent]) -> None:
        for ev in events:
            self.events.append((self.t, ev))
            if self.sink is not None:
                self.sink.write(
                    "/hexa/goal_status",
                    msgs.goal_status(ev.goal_id, int(ev.status), ev.text),
                    self.t,
                )

    def run_until(self, pred: Callable[[], bool], what: str, seconds: float = 5.0) -> None:
        for _ in range(int(seconds * self.rate)):
            self.step()
            if pred():
                return
        raise RuntimeError(f"lockstep: timed out after {seconds} s waiting for {what}")

    def run_for(self, seconds: float) -> None:
        for _ in range(int(round(seconds * self.rate))):
            self.step()

    # ------------------------------------------------------------------ requests and goals
    def request(self, what: str) -> tuple[bool, str]:
        """A controller service request ("enable", "disable", "estop", "reset") at ``t``."""
        if self.sink is not None:
            self.sink.write(REQUESTS_TOPIC, msgs.string(what), self.t)
        return apply_request(self.ctrl, what)

    def enable(self) -> None:
        """What ``controller`` does on enable: target IDLE, bridge reset, target enable, then
        the controller itself."""

        def idle() -> bool:
            s = self.bridge.target_status
            return s is not None and s.state == p.State.IDLE

        def cleared() -> bool:
            s = self.bridge.target_status
            return s is not None and not s.faults

        self.run_until(idle, "IDLE")
        self.bridge.reset()
        self.run_until(cleared, "faults cleared")
        self.bridge.request_mode(p.Mode.ENABLE)
        self.run_until(lambda: self.sim.firmware.state == p.State.ENABLED, "target ENABLED")
        ok, why = self.request("enable")
        if not ok:
            raise RuntimeError(f"lockstep: controller refused to enable: {why}")
        self.run_until(lambda: self.ctrl.state == ControllerState.ENABLED, "controller ENABLED")

    def goal(self, step: Step) -> list[GoalEvent]:
        """Give the IK core one scenario step's goal now (and record the goal message)."""
        wps = [Waypoint(w.position, w.orientation, w.t) for w in step.poses]
        if self.sink is not None:
            if step.kind == "pose":
                cdr = msgs.pose_stamped(0.0, wps[0].position, wps[0].orientation)
            else:
                cdr = msgs.path([(w.stamp, w.position, w.orientation) for w in wps])
            self.sink.write(step.topic, cdr, self.t)
        refusal = self.measured.refusal()
        if refusal:
            events = self.goals.reject(step.kind, None, refusal)
        elif step.kind == "pose":
            events = self.goals.pose_goal(self.t, wps[0].position, wps[0].orientation)
        elif step.kind == "path":
            events = self.goals.path_goal(self.t, wps)
        else:
            events = self.goals.trajectory_goal(self.t, wps)
        published = self.measured.events(events, self.t)
        self._publish(published)
        return published

    def run_step(self, step: Step, timeout: float = 60.0) -> list[GoalEvent]:
        """Give the goal, run until it has ended (reached as measured, or otherwise; or it was
        rejected), then ``step.settle`` more."""
        events = self.goal(step)
        if any(e.status.name == "REJECTED" for e in events):
            self.run_for(step.settle)
            return events
        self.run_until(
            lambda: not self.goals.moving and not self.measured.outcomes.goal_id,
            f"{step.phase} ended",
            timeout,
        )
        self.run_for(step.settle)
        return events


def apply_request(ctrl: Controller, what: str) -> tuple[bool, str]:
    if what == "enable":
        return ctrl.enable()
    if what == "disable":
        return ctrl.disable()
    if what == "estop":
        return ctrl.estop()
    if what == "reset":
        return ctrl.reset()
    return False, f"unknown controller request {what!r} (enable, disable, estop, reset)"


def run_metadata(extra: Mapping[str, Any]) -> dict[str, str]:
    """The ``hexa`` metadata record of a lockstep bag: what produced it, as JSON strings."""
    from hexa_recording.can_record import dbc_sha256

    out = {
        "producer": "hexa_bringup.lockstep",
        "joint_names": json.dumps(list(JOINT_NAMES)),
        "protocol_version": str(p.PROTOCOL_VERSION),
        "dbc_sha256": dbc_sha256(p.dbc_path()),
    }
    out.update({k: v if isinstance(v, str) else json.dumps(v) for k, v in extra.items()})
    return out


# ---------------------------------------------------------------------- golden bags
#: The IK limits of the live demo (the rest are the ik_service defaults): the yaw turn at up to
#: 1.0 rad/s (default 0.5: a 24 s turn).
DEMO_IK_OVERRIDES: dict[str, float] = {"angular_velocity": 1.0}
#: The golden bags run the same scenario with a faster yaw turn (1.5 rad/s) so that the yaw bag
#: stays under 2 MB; regress takes the limits from each bag's metadata (``ik_overrides``).
GOLDEN_IK_OVERRIDES: dict[str, float] = {"angular_velocity": 1.5}
#: The demo's payload (kg, centre of mass [m] in hexa_platform): on the simulated platform (the
#: target's mechanism) and in the IK core (the efforts it feeds forward). The golden bags too.
DEMO_PAYLOAD: tuple[float, tuple[float, float, float]] = (3.0, (0.0, 0.0, 0.05))


def demo_rig_setup(
    payload: tuple[float, tuple[float, float, float]] = DEMO_PAYLOAD,
) -> tuple[TargetConfig, DynamicsModel]:
    """The simulated target with the mechanism and ``payload``, and the IK core's dynamics
    with the same payload: the demo's configuration."""
    from hexa_hil_bridge.mechanism_config import MechanismConfig
    from hexa_kinematics.dynamics import Payload

    mass, com = payload
    target = TargetConfig(
        mechanism=MechanismConfig(enabled=True, payload_mass=mass, payload_com=com)
    )
    return target, DynamicsModel.default().with_payload(Payload.point(mass, com))


def demo_limits(overrides: Mapping[str, float] | None = None) -> MotionLimits:
    return MotionLimits.from_mapping(dict(DEMO_IK_OVERRIDES if overrides is None else overrides))


def record_phase(
    directory: Path, step_names: Sequence[str], stem: str, impl: str = "c"
) -> tuple[Path, LockstepRig]:
    """One golden bag: boot, enable, run the named scenario steps from home, settle.

    ``impl``: the target's firmware (:data:`IMPLS`; the golden bags are made with ``"c"``)."""
    from .scenario import demo_scenario

    steps = {s.phase: s for s in demo_scenario()}
    target, dynamics = demo_rig_setup()
    mass, com = DEMO_PAYLOAD
    meta = run_metadata(
        {
            "scenario_steps": list(step_names),
            "ik_overrides": GOLDEN_IK_OVERRIDES,
            "control_rate_hz": ControllerConfig().rate_hz,
            "target_impl": impl,
            # the IK core's dynamics: the payload it planned and fed forward with
            "dynamics": {"payload_mass": mass, "payload_com": list(com)},
            "target_mechanism": True,
        }
    )
    sink = BagSink(directory, stem, meta)
    rig = LockstepRig(
        limits=demo_limits(GOLDEN_IK_OVERRIDES), sink=sink, impl=impl, target=target,
        dynamics=dynamics,
    )  # fmt: skip
    try:
        rig.enable()
        rig.run_for(0.05)
        assert rig.log is not None
        rig.steps_from = len(rig.log.t)  # the scenario steps start here (after enabling)
        for name in step_names:
            rig.run_step(steps[name])
    finally:
        rig.close()
    assert sink.path is not None
    return sink.path, rig


GOLDEN_PHASES: dict[str, tuple[str, ...]] = {
    "golden_home_reject": ("home", "reject"),
    "golden_circle": ("circle",),
    "golden_tilt": ("tilt",),
    "golden_yaw": ("yaw",),
}


def main(argv: Sequence[str] | None = None) -> int:
    import argparse
    import sys

    ap = argparse.ArgumentParser(
        prog="hexa_bringup.lockstep",
        description="Run the demo scenario in lockstep (simulated time) and write the golden "
        "bags for regress (one per phase group) into DIR.",
    )
    ap.add_argument("--golden", metavar="DIR", required=True, type=Path)
    ap.add_argument("--only", nargs="*", choices=sorted(GOLDEN_PHASES), default=None)
    a = ap.parse_args(argv)
    a.golden.mkdir(parents=True, exist_ok=True)
    for stem, names in GOLDEN_PHASES.items():
        if a.only and stem not in a.only:
            continue
        for old in a.golden.glob(f"{stem}_*.mcap"):
            old.unlink()
        path, rig = record_phase(a.golden, names, stem)
        final = path.with_name(f"{stem}.mcap")
        path.replace(final)
        size = final.stat().st_size
        assert rig.log is not None
        err = np.asarray(rig.log.setpoints[rig.steps_from :]) - np.asarray(
            rig.log.positions[rig.steps_from :]
        )
        rms = float(np.sqrt((err**2).mean(axis=0)).max()) if err.size else 0.0
        peak = float(np.abs(err).max()) if err.size else 0.0
        print(
            f"{final}: {size / 1e6:.2f} MB, {rig.cycles} cycles "
            f"({rig.cycles / rig.rate:.1f} s simulated), "
            f"{sum(rig.sink.counts.values()) if rig.sink else 0} messages; tracking during "
            f"{'+'.join(names)}: RMS {rms * 1e3:.3f} mrad (worst drive), max {peak * 1e3:.2f} mrad"
        )
        if size > 2_000_000:
            print(f"{final}: larger than 2 MB", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
