"""``hil_bridge``: the ROS side of the CAN link to the C2000 target (a thin lifecycle node).

Lifecycle: configure opens the bus from parameters, activate starts the cyclic exchange (a thread
sleeping to absolute deadlines; CAN receive runs on python-can's Notifier thread), deactivate
stops commanding, cleanup closes the bus. With ``autostart`` (default) the node configures and
activates itself, for installs without a lifecycle manager.

Topics: subscribes ``/hexa/drive_commands`` (sensor_msgs/JointState, effort in N·m, names
drive_a1..drive_b3 in any order); publishes ``/hexa/drive_states`` (JointState: position rad,
velocity rad/s, effort N·m; header stamp = CAN receive time of the frame that completed the set),
``/diagnostics``, and with ``publish_can_frames`` ``/hexa/can/rx`` and ``/hexa/can/tx``
(hexa_msgs_py/CanFrame). Services: ``/hexa/hil_bridge/enable`` (std_srvs/SetBool: ask the target
to enable or disable), ``/hexa/hil_bridge/estop`` and ``/hexa/hil_bridge/reset``
(std_srvs/Trigger). The protocol logic is in :mod:`hexa_hil_bridge.bridge_core`.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import can
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from hexa_msgs_py.msg import CanFrame
from hexa_recording.can_record import CanRecorder, dbc_sha256
from hexa_recording.mcap_writer import RecorderError
from hexa_recording.run_metadata import mechanism_metadata
from hexa_runtime.joint_state_cdr import JointStateEncoder
from hexa_runtime.params import Param, declare_parameters
from hexa_runtime.realtime import check_priority
from hexa_runtime.ros_main import run_node

from . import __version__
from . import protocol as p
from .bridge_core import JOINT_NAMES, BridgeConfig, BridgeCore, BridgeError, DriveState
from .bridge_runner import BridgeRunner
from .ipc_bus import INTERFACE as IPC_INTERFACE
from .ipc_bus import register as register_ipc

#: No ranges here: a lifecycle node checks its values at configure, which fails with the reason
#: (a bad value must not stop the node from starting and being reconfigured).
PARAMETERS: dict[str, Param] = {
    "interface": Param(
        "socketcan", "python-can interface: socketcan, virtual, or any python-can name"
    ),
    "channel": Param("vcan0", "CAN channel (socketcan: the network interface, e.g. vcan0 or can0)"),
    "bitrate": Param(
        1000000, "bit/s, for interfaces that set it (socketcan takes it from ip link)"
    ),
    "fd": Param(False, "open the bus in CAN FD mode (the protocol itself is classic CAN)"),
    "cycle_rate": Param(500.0, "Hz: rate of the command frames and of the link supervision"),
    "heartbeat_period": Param(
        0.02, "s: host heartbeat period (also sent at once on a mode change)"
    ),
    "command_timeout": Param(0.05, "s: an effort command older than this is not sent"),
    "silent_cycles": Param(5, "cycles without any target frame before TARGET_SILENT"),
    "malformed_limit": Param(20, "malformed frames within 1 s before MALFORMED_BURST"),
    "max_effort": Param(
        30.0, "N·m: a command beyond this is rejected (the target has its own limit)"
    ),
    "publish_can_frames": Param(False, "publish every frame on /hexa/can/rx and /hexa/can/tx"),
    "record": Param(
        False, "write every CAN frame sent and received into MCAP (hexa_msgs_py/CanFrame)"
    ),
    "record_path": Param("bags", "directory of the CAN recording"),
    "record_max_bytes": Param(0, "rotate the recording file at this size (0: never)"),
    "record_max_seconds": Param(0.0, "rotate the recording file after this long (0: never)"),
    "geometry_file": Param(
        "", "geometry YAML for the recording's metadata (empty: hexa_kinematics')"
    ),
    "controller_config": Param("", "controller parameter file for the metadata (empty: installed)"),
    "diagnostics_period": Param(1.0, "s: period of /diagnostics"),
    "realtime_priority": Param(
        50,
        "SCHED_FIFO priority of the cycle thread where permitted, 0..99 (0: normal scheduling)",
    ),
    "autostart": Param(True, "configure and activate at start (no lifecycle manager needed)"),
}


def _stamp(t: float) -> Time:
    sec = math.floor(t)
    return Time(sec=int(sec), nanosec=int((t - sec) * 1e9))


class HilBridgeNode(LifecycleNode):
    """Lifecycle node around :class:`BridgeCore`.

    ``host_cycle=True`` (the all-in-one runner's fused cycle,
    :class:`~hexa_runtime.host_cycle.HostCycle`): the node starts no receive or cycle thread and
    does not subscribe ``/hexa/drive_commands``; the outside cycle calls :meth:`cycle_read` and
    :meth:`cycle_write` (its ``CycleHardware`` protocol), and gets each drive state through
    :attr:`state_hook` (it is still published).
    """

    def __init__(self, *, host_cycle: bool = False, **kwargs: Any) -> None:
        super().__init__("hil_bridge", **kwargs)
        self.host_cycle = host_cycle
        #: called with (state, CAN time, its CDR bytes) after each /hexa/drive_states publish
        self.state_hook: Callable[[DriveState, float, bytes], None] | None = None
        #: held by cycle_read()/cycle_write(), and by deactivate/cleanup
        self.cycle_lock = threading.Lock()
        #: the outside cycle's rate (Hz): configure refuses another cycle_rate
        self.required_cycle_hz: float | None = None
        declare_parameters(self, PARAMETERS)
        self._lock = threading.Lock()  # every call into the core, here and in the runner
        self.core: BridgeCore | None = None
        self.bus: can.BusABC | None = None
        self.runner: BridgeRunner | None = None
        self._publish_frames = False
        self.recorder: CanRecorder | None = None
        self.recording_error = "none"
        self._diag_prev: tuple[float, tuple[int, int, int, int]] | None = None
        self._bitrate = 1_000_000
        self._priority = 0  #: realtime_priority, read at configure
        self._channel = ""  #: header.frame_id of the CanFrame messages (the CAN channel)
        self._pub_state: Any = None
        self._state_encoder = JointStateEncoder(JOINT_NAMES)
        self._pub_diag: Any = None
        self._pub_rx: Any = None
        self._pub_tx: Any = None
        self._entities: list[Any] = []

    # ------------------------------------------------------------------ lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        param = {n: self.get_parameter(n).value for n in PARAMETERS}
        try:
            config = BridgeConfig(
                cycle_hz=float(param["cycle_rate"]),
                heartbeat_period=float(param["heartbeat_period"]),
                command_timeout=float(param["command_timeout"]),
                silent_cycles=int(param["silent_cycles"]),
                malformed_limit=int(param["malformed_limit"]),
                max_effort=float(param["max_effort"]),
            )
            self._priority = check_priority(param["realtime_priority"], "realtime_priority")
        except (BridgeError, TypeError, ValueError) as exc:
            self.get_logger().error(f"configure failed: {exc}")
            return TransitionCallbackReturn.FAILURE
        required = self.required_cycle_hz
        if required is not None and config.cycle_hz != required:
            self.get_logger().error(
                f"configure failed: cycle_rate = {config.cycle_hz:g} Hz, but this bridge is "
                f"cycled by the host cycle at {required:g} Hz (the controller's rate)"
            )
            return TransitionCallbackReturn.FAILURE
        try:
            kwargs: dict[str, Any] = {"interface": param["interface"], "channel": param["channel"]}
            if param["interface"] != "socketcan":
                kwargs["bitrate"] = int(param["bitrate"])
            if param["fd"]:
                kwargs["fd"] = True
            if kwargs.get("interface") == IPC_INTERFACE:
                register_ipc()
            self.bus = can.Bus(**kwargs)
        except Exception as exc:  # noqa: BLE001 - any interface error ends configure cleanly
            self.get_logger().error(
                f"configure failed: cannot open CAN bus {param['interface']}:{param['channel']}: "
                f"{exc}"
            )
            return TransitionCallbackReturn.FAILURE
        self.core = BridgeCore(config)
        self.recorder = None
        if param["record"]:
            self.recorder = self._open_recorder(param)
        self._bitrate = max(1, int(param["bitrate"]))
        self._channel = str(param["channel"])
        self._diag_prev = None
        self._publish_frames = bool(param["publish_can_frames"])
        # History 100: a reader stalled for up to 0.2 s (e.g. the recorder) loses nothing.
        self._pub_state = self.create_lifecycle_publisher(JointState, "/hexa/drive_states", 100)
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        if self._publish_frames:
            self._pub_rx = self.create_publisher(CanFrame, "/hexa/can/rx", 100)
            self._pub_tx = self.create_publisher(CanFrame, "/hexa/can/tx", 100)
        # (entity, its destroy_* method): destroyed on cleanup, so configure can run again.
        self._entities = [
            (
                self.create_service(SetBool, "/hexa/hil_bridge/enable", self._srv_enable),
                self.destroy_service,
            ),
            (
                self.create_service(Trigger, "/hexa/hil_bridge/estop", self._srv_estop),
                self.destroy_service,
            ),
            (
                self.create_service(Trigger, "/hexa/hil_bridge/reset", self._srv_reset),
                self.destroy_service,
            ),
            (
                self.create_service(
                    Trigger, "/hexa/hil_bridge/resync_positions", self._srv_resync_positions
                ),
                self.destroy_service,
            ),
            (
                self.create_timer(float(param["diagnostics_period"]), self._publish_diagnostics),
                self.destroy_timer,
            ),
        ]
        if not self.host_cycle:  # else the outside cycle hands the commands over
            sub = self.create_subscription(JointState, "/hexa/drive_commands", self._on_command, 10)
            self._entities.append((sub, self.destroy_subscription))
        self.get_logger().info(
            f"configured: {param['interface']}:{param['channel']} at {config.cycle_hz:g} Hz"
            + (" (cycled by the host cycle)" if self.host_cycle else "")
        )
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        assert self.core is not None and self.bus is not None
        self.runner = BridgeRunner(
            self.bus,
            self.core,
            on_state=self._publish_state,
            on_frame=self._on_frame if (self._publish_frames or self.recorder) else None,
            lock=self._lock,
            priority=self._priority,
        )
        self.runner.start(threads=not self.host_cycle)
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_cycle()
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def _stop_cycle(self) -> None:
        with self.cycle_lock:  # an outside cycle in progress finishes first
            if self.runner is not None:
                self.runner.stop()
                self.runner = None

    def _teardown(self) -> None:
        self._stop_cycle()
        for entity, destroy in self._entities:
            destroy(entity)
        self._entities = []
        for pub in (self._pub_rx, self._pub_tx, self._pub_diag):
            if pub is not None:
                self.destroy_publisher(pub)
        if self._pub_state is not None:
            self.destroy_lifecycle_publisher(self._pub_state)
        self._pub_state = self._pub_rx = self._pub_tx = self._pub_diag = None
        if self.bus is not None:
            self.bus.shutdown()
            self.bus = None
        if self.recorder is not None:
            self.recorder.close()
            self.recorder = None
        self.core = None

    # ------------------------------------------------------------------ ROS I/O
    def _publish_state(self, state: DriveState, can_time: float) -> None:
        """Runner's receive thread: one complete feedback set -> /hexa/drive_states."""
        # CDR bytes built directly (joint_state_cdr): rclpy's message conversion in publish()
        # would hold the GIL ~25 µs more for each of the 500 sets a second.
        if self._pub_state is not None:
            data = self._state_encoder.encode(
                int(can_time * 1e9), state.positions, state.velocities, state.efforts
            )
            self._pub_state.publish(data)
            hook = self.state_hook
            if hook is not None:
                hook(state, can_time, data)

    def _on_frame(self, msg: can.Message, rx: bool) -> None:
        """Runner's CAN threads: every frame to /hexa/can/rx|tx and/or into the recording."""
        rec = self.recorder
        if rec is not None:
            rec.add(
                msg.arbitration_id,
                bytes(msg.data),
                msg.timestamp,
                is_rx=rx,
                is_extended=msg.is_extended_id,
                is_rtr=msg.is_remote_frame,
                is_error=msg.is_error_frame,
                is_fd=msg.is_fd,
            )
        pub = self._pub_rx if rx else self._pub_tx
        if pub is not None:
            pub.publish(self._frame_msg(msg, rx))

    def _open_recorder(self, param: dict[str, Any]) -> CanRecorder | None:
        """The bridge's own CAN recording; a failure is reported and the bridge runs without."""
        mechanism, warnings = mechanism_metadata(param["geometry_file"], param["controller_config"])
        for warning in warnings:  # metadata never stops the recording
            self.get_logger().warning(warning)
        meta = {
            "node": "hil_bridge",
            "protocol_version": str(p.PROTOCOL_VERSION),
            "dbc_sha256": dbc_sha256(p.dbc_path()),
            "hexa_hil_bridge_version": __version__,
            **mechanism,
            **{f"param.{k}": str(v) for k, v in sorted(param.items())},
        }
        try:
            rec = CanRecorder(
                param["record_path"],
                meta,
                max_bytes=int(param["record_max_bytes"]),
                max_seconds=float(param["record_max_seconds"]),
                frame_id=str(param["channel"]),
            )
        except (RecorderError, OSError, ValueError) as exc:
            self.recording_error = f"recording off: {exc}"
            self.get_logger().error(self.recording_error)
            return None
        self.get_logger().info(f"recording CAN frames into {rec.writer.current_file}")
        return rec

    def _frame_msg(self, msg: can.Message, rx: bool) -> CanFrame:
        f = CanFrame()
        f.header.stamp = _stamp(msg.timestamp)
        f.header.frame_id = self._channel  # the CAN channel, as ROS 2 socketcan drivers do
        f.id = int(msg.arbitration_id)
        f.is_rtr = bool(msg.is_remote_frame)
        f.is_extended = bool(msg.is_extended_id)
        f.is_error = bool(msg.is_error_frame)
        f.is_rx = rx
        f.is_fd = bool(msg.is_fd)
        f.dlc = int(msg.dlc)
        f.data = bytes(msg.data)
        return f

    def _on_command(self, msg: JointState) -> None:
        core = self.core
        if core is None:
            return
        try:
            efforts = command_efforts(msg)
        except BridgeError as exc:
            with self._lock:
                core.stats.commands_rejected += 1
            self.get_logger().warning(
                f"/hexa/drive_commands rejected: {exc}", throttle_duration_sec=1.0
            )
            return
        self.apply_command(efforts)

    # ------------------------------------------------------------------ host cycle participant
    # (hexa_runtime.host_cycle.CycleHardware: the fused cycle calls only these)
    @property
    def cycle_hz(self) -> float:
        return float(self.get_parameter("cycle_rate").value)

    def cycle_read(self) -> int:
        """Read the waiting frames (states go out through :attr:`state_hook`)."""
        with self.cycle_lock:
            runner = self.runner
            return runner.read() if runner is not None else 0

    def cycle_write(self, now: float, efforts: list[float] | None) -> None:
        """Take the command of this cycle (None: none) and send the cycle's frames."""
        with self.cycle_lock:
            if self.runner is None:
                return
            if efforts is not None:
                self.apply_command(efforts)
            self.runner.write(now)

    def count_overrun(self) -> None:
        runner = self.runner
        if runner is not None:
            runner.loop_overruns += 1

    def apply_command(self, efforts: list[float]) -> None:
        """Efforts (N·m, JOINT_NAMES order) to send from now on; a bad one is logged and
        counted (the core keeps the previous command, which then ages out)."""
        core = self.core
        if core is None:
            return
        try:
            with self._lock:
                core.set_command(efforts, time.monotonic())
        except BridgeError as exc:  # counted by the core
            source = "host cycle" if self.host_cycle else "/hexa/drive_commands"
            self.get_logger().warning(
                f"drive command from {source} rejected: {exc}", throttle_duration_sec=1.0
            )

    def _srv_enable(self, req: SetBool.Request, res: SetBool.Response) -> SetBool.Response:
        return self._mode_service(p.Mode.ENABLE if req.data else p.Mode.DISABLE, res)

    def _srv_estop(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        return self._mode_service(p.Mode.ESTOP, res)

    def _mode_service(self, mode: p.Mode, res: Any) -> Any:
        core = self.core
        if core is None or not core.active:
            res.success, res.message = False, "the bridge is not active"
            return res
        try:
            with self._lock:
                core.request_mode(mode)
        except BridgeError as exc:
            res.success, res.message = False, str(exc)
            return res
        res.success, res.message = True, f"requested {mode.name}"
        return res

    def _srv_reset(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        core = self.core
        if core is None:
            res.success, res.message = False, "the bridge is not configured"
            return res
        with self._lock:
            core.reset()
        res.success, res.message = True, "bridge faults cleared; FAULT_RESET sent to the target"
        return res

    def _srv_resync_positions(
        self, req: Trigger.Request, res: Trigger.Response
    ) -> Trigger.Response:
        core = self.core
        if core is None:
            res.success, res.message = False, "the bridge is not configured"
            return res
        try:
            with self._lock:
                core.resync_positions()
        except BridgeError as exc:
            res.success, res.message = False, str(exc)
            return res
        res.success = True
        res.message = (
            "positions re-read from the next feedback (the angles within the turn, as at start-up)"
        )
        return res

    def _publish_diagnostics(self) -> None:
        core = self.core
        if core is None or self._pub_diag is None:
            return
        with self._lock:
            values = core.summary(time.monotonic())
            faults = core.faults
            status = core.target_status
        now = time.monotonic()
        st = core.stats
        counts = (st.tx_frames, st.rx_frames, st.tx_bits, st.rx_bits)
        prev = self._diag_prev
        if prev is not None and now > prev[0]:
            dt = now - prev[0]
            values["tx_frames_per_s"] = round((counts[0] - prev[1][0]) / dt, 1)
            values["rx_frames_per_s"] = round((counts[1] - prev[1][1]) / dt, 1)
            bits = (counts[2] - prev[1][2]) + (counts[3] - prev[1][3])
            values["bus_load_percent"] = round(100.0 * bits / dt / self._bitrate, 2)
        self._diag_prev = (now, counts)
        r = self.runner
        values["loop_overruns"] = r.loop_overruns if r else 0
        values["loop_scheduling"] = r.scheduling if r else "not started"
        values["tx_errors"] = r.tx_errors if r else 0
        values["rx_handler_errors"] = r.handler_errors if r else 0
        values["late_states_skipped"] = r.late_states_skipped if r else 0
        values["rx_backlog_dropped"] = r.rx_backlog_dropped if r else 0
        values["rx_backlog_max"] = r.rx_backlog_max if r else 0
        values["rx_before_start"] = r.rx_before_start if r else 0
        rec = self.recorder
        if rec is not None:
            values["recording_file"] = str(rec.writer.current_file)
            values["recorded_frames"] = rec.written
            values["recording_dropped"] = rec.dropped
            if rec.error:
                self.recording_error = rec.error
        values["recording_error"] = self.recording_error
        d = DiagnosticStatus()
        d.name = "hexa/hil_bridge"
        d.hardware_id = "can"
        if faults:
            d.level, d.message = DiagnosticStatus.ERROR, f"bridge fault: {values['fault_reasons']}"
        elif status is None:
            d.level, d.message = DiagnosticStatus.WARN, "no status from the target yet"
        elif status.state in (p.State.FAULT, p.State.ESTOP):
            d.level, d.message = DiagnosticStatus.ERROR, f"target in {status.state.name}"
        else:
            d.level, d.message = DiagnosticStatus.OK, f"target {status.state.name}"
        d.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [d]
        self._pub_diag.publish(arr)


def command_efforts(msg: JointState) -> list[float]:
    """Efforts (N·m) in JOINT_NAMES order from a JointState; raises BridgeError if malformed."""
    names = list(msg.name)
    efforts = list(msg.effort)
    if sorted(names) != sorted(JOINT_NAMES):
        raise BridgeError(
            f"names must be exactly {', '.join(JOINT_NAMES)} (any order), got {names}"
        )
    if len(efforts) != len(names):
        raise BridgeError(f"effort has {len(efforts)} values for {len(names)} names")
    by_name = dict(zip(names, efforts, strict=True))
    return [float(by_name[n]) for n in JOINT_NAMES]


def _autostart(node: HilBridgeNode) -> bool:
    if not node.get_parameter("autostart").value:
        return True
    if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
        return False
    node.trigger_activate()
    return True


def main(args: list[str] | None = None) -> int:
    return run_node(
        HilBridgeNode,
        args,
        name="hil_bridge",
        start=_autostart,
        stop=lambda node: node._teardown(),
    )


if __name__ == "__main__":
    sys.exit(main())
