"""``controller``: per-axis control loops at a fixed rate (a thin node around the ROS-free core).

Subscribes ``/hexa/drive_setpoints`` and ``/hexa/drive_states`` (sensor_msgs/JointState), publishes
``/hexa/drive_commands`` (JointState, effort in N·m) from a thread sleeping to absolute deadlines
(rclpy timers drop ticks, docs/architecture.md §3). The newest setpoint and state are handed to the
thread under a lock, so the loop never waits for DDS.

Timing (docs/control.md, "The node's loop"): the cycle thread runs at SCHED_FIFO priority
:data:`LOOP_PRIORITY` where permitted (else normal scheduling, noted on /diagnostics; see
:mod:`hexa_runtime.realtime`). The subscriptions are raw: the executor thread, which holds the
GIL the cycle thread waits for, only reads the positions and velocities out of the CDR bytes
(:mod:`hexa_runtime.joint_state_cdr`; other messages take the reference path, ``_ordered``).
``main()`` sets a switch interval of :data:`SWITCH_INTERVAL` and freezes the garbage collector's
start-up objects (:func:`configure_process`). Services: ``/hexa/controller/enable``
(std_srvs/SetBool), ``/hexa/controller/estop`` and ``/hexa/controller/reset`` (std_srvs/Trigger).
With ``manage_bridge`` (default) these also drive the HIL bridge: enable = bridge reset, then
bridge enable; disable and e-stop are passed on. ``/diagnostics``: state and reason, loop period
p50/p99/max, overruns, execution time, per-axis following error. ``/hexa/controller/state``
(std_msgs/String, transient local): ``"STATE: reason"`` on every change of state.

Every parameter of :class:`hexa_controller.config.ControllerConfig` is a ROS parameter (per-axis
ones take a number or a list of six); ``--params-file config/controller.yaml`` loads the defaults.
"""

from __future__ import annotations

import math
import struct
import sys
import threading
import time
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from hexa_runtime.deadline import run_at_rate
from hexa_runtime.gc_policy import quiet_gc
from hexa_runtime.joint_state_cdr import JointStateDecoder, JointStateEncoder
from hexa_runtime.params import declare_parameters
from hexa_runtime.realtime import make_current_thread_realtime
from hexa_runtime.ros_main import run_node, start_side_executor

from .config import ControllerConfig, ControllerConfigError
from .params import NODE_EXTRAS, PARAMETERS
from .supervisor import Commands, Controller, ControllerState

JOINT_NAMES = ("drive_a1", "drive_b1", "drive_a2", "drive_b2", "drive_a3", "drive_b3")

LOOP_PRIORITY = 50  #: SCHED_FIFO priority of the cycle thread (HEXA_CONTROLLER_REALTIME=0: off)
SWITCH_INTERVAL = 0.00005  #: s, sys.setswitchinterval of the controller's process (main())
STATS_WINDOW = 5000  #: cycles in the /diagnostics period and execution-time statistics


def configure_process() -> None:
    """Process settings of the controller; :func:`main` applies them once the node exists.

    - ``sys.setswitchinterval(SWITCH_INTERVAL)``: a thread waiting for the GIL asks the holder to
      hand it over after this long (Python's default 5 ms, run_node's 0.2 ms). The cycle thread
      waits at most about this long for an executor callback running Python.
    - :func:`hexa_runtime.gc_policy.quiet_gc`: the start-up objects (rclpy, numpy, messages:
      ~35,000) are frozen out of the collector, automatic full collections are off and the
      survivors are frozen every second, so no collection holds the GIL for long (a full one
      took 8 ms with the start-up objects, and grows with what the process keeps).
    """
    sys.setswitchinterval(SWITCH_INTERVAL)
    quiet_gc()


_STAMP = struct.Struct("<iI")


def _stamp_of(buf: bytes) -> float | None:
    """The header stamp (s) of little-endian JointState CDR; None if zero (not stamped)."""
    sec, nsec = _STAMP.unpack_from(buf, 4)
    return sec + nsec * 1e-9 if sec or nsec else None


def _header_stamp(msg: Any) -> float | None:
    st = msg.header.stamp
    return st.sec + st.nanosec * 1e-9 if st.sec or st.nanosec else None


class Samples:
    """The newest ``capacity`` float samples (loop periods, execution times) in a ring buffer.

    One writer (the cycle thread) appends; readers copy with :meth:`recent`. :meth:`clear`
    starts a new window without touching the writer's index (no lock, no lost update).
    """

    def __init__(self, capacity: int = 1 << 18) -> None:
        self._buf = np.zeros(capacity)
        self._cap = capacity
        self._count = 0
        self._start = 0

    def append(self, value: float) -> None:
        k = self._count
        self._buf[k % self._cap] = value
        self._count = k + 1

    def clear(self) -> None:
        self._start = self._count

    def __len__(self) -> int:
        return min(self._count - self._start, self._cap)

    def recent(self, n: int | None = None) -> np.ndarray:
        """A copy of the newest ``n`` samples (all since :meth:`clear` if None), oldest first."""
        count = self._count
        avail = min(count - self._start, self._cap)
        n = avail if n is None else max(0, min(n, avail))
        if n == 0:
            return np.empty(0)
        i, j = (count - n) % self._cap, count % self._cap
        if i < j:
            return self._buf[i:j].copy()
        return np.concatenate((self._buf[i:], self._buf[:j]))


def _ordered(msg: JointState, field: str) -> list[float] | None:
    """``field`` of a JointState in JOINT_NAMES order, or None if names/lengths do not fit."""
    values = list(getattr(msg, field))
    names = list(msg.name)
    if len(values) != len(names) or sorted(names) != sorted(JOINT_NAMES):
        return None
    by = dict(zip(names, values, strict=True))
    return [float(by[n]) for n in JOINT_NAMES]


#: s the enable waits for the bridge's enable service before it takes it that there is none
BRIDGE_DISCOVERY_TIMEOUT = 2.0


class ControllerNode(Node):
    """The controller node. ``host_cycle=True`` (the all-in-one runner's host cycle,
    :class:`~hexa_runtime.host_cycle.HostCycle`): no cycle thread and no drive-state
    subscription; the outside cycle hands the states over (:meth:`feed_state`) and calls
    :meth:`step` at the controller's rate. ``cycle_setpoints=True`` (with it, when
    ik_service runs in that cycle too): no setpoint subscription either (:meth:`feed_setpoint`).
    The commands are published either way."""

    def __init__(
        self, *, host_cycle: bool = False, cycle_setpoints: bool = False, **kwargs: Any
    ) -> None:
        super().__init__("controller", **kwargs)
        self.host_cycle = host_cycle
        declared = declare_parameters(self, PARAMETERS)
        self._age_from_stamp = bool(self.get_parameter("feedback_age_from_stamp").value)
        self.stamp_ages = Samples(1 << 16)  #: s, now - drive state stamp, per cycle
        values = {n: v for n, v in declared.items() if n not in NODE_EXTRAS}
        self.config = ControllerConfig.from_mapping(values)  # ControllerConfigError names the key
        self.core = Controller(self.config)
        self.lock = threading.Lock()
        # (positions, velocities, receive time (monotonic), header stamp (s) or None)
        #: (positions, velocities, received, stamp, efforts)
        self._setpoint: (
            tuple[list[float], list[float] | None, float, float | None, list[float] | None] | None
        ) = None
        self._state: tuple[list[float], list[float], float, float | None] | None = None
        self.rejected_inputs = 0
        self.periods = Samples()  #: s, start-to-start time of consecutive cycles
        self.exec_times = Samples()  #: s, wall time of each cycle
        self.loop_scheduling = "starting"  #: how the cycle thread is scheduled (realtime.py)
        self.overruns = 0
        self.nonzero_while_disabled = 0  # must stay 0: checked by tests
        self.last: Commands | None = None
        # History 100: a recorder or other reader stalled for up to 0.2 s loses nothing (the
        # controller-side subscribers keep their own depth).
        self.pub = self.create_publisher(JointState, "/hexa/drive_commands", 100)
        # CDR bytes built directly (joint_state_cdr): rclpy's message conversion in publish()
        # would hold the GIL for ~25 µs more every cycle.
        self._encoder = JointStateEncoder(JOINT_NAMES)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # Every service request, as it is applied to the core (so a bag can be regressed:
        # regress replays them into the controller core at their log times).
        self.pub_requests = self.create_publisher(String, "/hexa/controller/requests", 20)
        self._decoder = JointStateDecoder(JOINT_NAMES)
        if not (host_cycle and cycle_setpoints):
            self.create_subscription(
                JointState, "/hexa/drive_setpoints", self._on_setpoint_raw, 10, raw=True
            )
        if not host_cycle:
            self.create_subscription(
                JointState, "/hexa/drive_states", self._on_state_raw, 10, raw=True
            )
        # The enable service answers once the outcome is known (ENABLED, or refused with the
        # reason), so it waits: on a node and executor thread of its own, never this node's
        # executor, which must go on taking drive states and bridge answers meanwhile.
        self._enable_node = rclpy.create_node("controller_enable", context=self.context)
        self._enable_node.create_service(SetBool, "/hexa/controller/enable", self._srv_enable)
        self._enable_executor = EventsExecutor(context=self.context)
        self._enable_executor.add_node(self._enable_node)
        self.create_service(Trigger, "/hexa/controller/estop", self._srv_estop)
        self.create_service(Trigger, "/hexa/controller/reset", self._srv_reset)
        self._bridge = bool(self.get_parameter("manage_bridge").value)
        self._cli_enable = self.create_client(SetBool, "/hexa/hil_bridge/enable")
        self._cli_estop = self.create_client(Trigger, "/hexa/hil_bridge/estop")
        self._cli_reset = self.create_client(Trigger, "/hexa/hil_bridge/reset")
        self.create_timer(float(self.get_parameter("diagnostics_period").value), self._diagnostics)
        self._bridge_enabled = False  #: this controller enabled the bridge and has not undone it
        # "STATE: reason" on every change (checked at 50 Hz, off the cycle thread); the last
        # one stays for late subscribers (ik_service ends goals on it).
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_state = self.create_publisher(String, "/hexa/controller/state", latched)
        self._published_state = ""
        self.create_timer(0.02, self._follow_bridge)
        self._stop = threading.Event()
        self._last_step: float | None = None  #: monotonic start of the previous cycle
        self._thread: threading.Thread | None = None
        if not host_cycle:
            self._thread = threading.Thread(target=self._loop, name="controller_loop", daemon=True)
            self._thread.start()
        self._enable_thread = start_side_executor(
            self._enable_executor, self._stop, self.context, "controller_enable"
        )

    # ------------------------------------------------------------------ inputs (executor thread)
    def _deserialize(self, buf: bytes) -> JointState | None:
        try:
            return deserialize_message(buf, JointState)
        except Exception:  # noqa: BLE001 - malformed bytes: an input to reject, not a crash
            self.rejected_inputs += 1
            return None

    def _on_setpoint_raw(self, buf: bytes) -> None:
        fast = self._decoder.decode_all(buf)
        if fast is None:  # not the common layout: the reference path decides
            msg = self._deserialize(buf)
            if msg is not None:
                self._on_setpoint(msg)
            return
        # little-endian: decode_all() checked
        self.feed_setpoint(fast[0], fast[1], _stamp_of(buf), fast[2])

    def feed_setpoint(
        self,
        positions: list[float],
        velocities: list[float] | None,
        stamp: float | None,
        efforts: list[float] | None = None,
    ) -> None:
        """The newest setpoint (rad, rad/s, JOINT_NAMES order; stamp s since the epoch or None;
        efforts N·m, the torque feedforward, or None), received now."""
        with self.lock:
            self._setpoint = (positions, velocities, time.monotonic(), stamp, efforts)

    def _on_state_raw(self, buf: bytes) -> None:
        fast = self._decoder.decode(buf)
        if fast is None or fast[1] is None:  # (a state without velocities is rejected there)
            msg = self._deserialize(buf)
            if msg is not None:
                self._on_state(msg)
            return
        self.feed_state(fast[0], fast[1], _stamp_of(buf))

    def feed_state(
        self, positions: list[float], velocities: list[float], stamp: float | None
    ) -> None:
        """The newest drive state (rad, rad/s, JOINT_NAMES order; stamp = its CAN receive time,
        s since the epoch, or None), received now."""
        with self.lock:
            self._state = (positions, velocities, time.monotonic(), stamp)

    def _on_setpoint(self, msg: JointState) -> None:
        """Reference path of a setpoint (any name order); the fast path must agree with it."""
        pos = _ordered(msg, "position")
        if pos is None:
            self.rejected_inputs += 1
            self.get_logger().warning(
                "drive_setpoints rejected: names must be drive_a1..drive_b3 with one position each",
                throttle_duration_sec=1.0,
            )
            return
        vel = _ordered(msg, "velocity") if len(msg.velocity) else None
        eff = _ordered(msg, "effort") if len(msg.effort) else None
        with self.lock:
            self._setpoint = (pos, vel, time.monotonic(), _header_stamp(msg), eff)

    def _on_state(self, msg: JointState) -> None:
        """Reference path of a drive state; the fast path must agree with it."""
        pos = _ordered(msg, "position")
        vel = _ordered(msg, "velocity")
        if pos is None or vel is None:
            self.rejected_inputs += 1
            return
        with self.lock:
            self._state = (pos, vel, time.monotonic(), _header_stamp(msg))

    # ------------------------------------------------------------------ the loop
    def _loop(self) -> None:
        self.loop_scheduling = make_current_thread_realtime(LOOP_PRIORITY)
        run_at_rate(self.config.rate_hz, self._stop, self.step, self._count_overrun)

    def _count_overrun(self, missed: int) -> None:
        self.count_overrun()

    # host cycle participant (hexa_runtime.host_cycle.CycleController), with feed_state,
    # feed_setpoint and step
    @property
    def rate_hz(self) -> float:
        return float(self.config.rate_hz)

    def count_overrun(self) -> None:
        self.overruns += 1  # one per skip ahead, however many periods it skipped

    def log_error(self, text: str) -> None:
        self.get_logger().error(text, throttle_duration_sec=1.0)

    def step(self, t0: float) -> list[float] | None:
        """One control cycle starting at ``t0`` (monotonic s): publish and return the efforts
        (N·m, JOINT_NAMES order; zeros unless ENABLED). The period and execution time count
        into the diagnostics. Never raises: a failed cycle is logged, publishes nothing and
        returns None (the bridge's last command then ages out)."""
        last = self._last_step
        step = 1.0 / self.config.rate_hz if last is None else t0 - last
        if last is not None:
            self.periods.append(t0 - last)
        self._last_step = t0
        efforts = None
        try:
            efforts = self._cycle(t0, step)
        except Exception as exc:  # noqa: BLE001 - the loop must never die
            self.get_logger().error(f"control cycle failed: {exc!r}", throttle_duration_sec=1.0)
        self.exec_times.append(time.monotonic() - t0)
        return efforts

    def _cycle(self, now: float, dt: float) -> list[float]:
        with self.lock:
            sp, st = self._setpoint, self._state
            # The core's values entry point: no Setpoints/DriveStates objects per cycle.
            if sp is None:
                sp_pos = sp_vel = sp_stamp = sp_eff = None
                sp_age = 0.0
            else:
                sp_pos, sp_vel, sp_age, sp_stamp = sp[0], sp[1], now - sp[2], sp[3]
                sp_eff = sp[4]
            q = qd = st_stamp = None
            age = 0.0
            if st is not None:
                q, qd, st_stamp = st[0], st[1], st[3]
                age = now - st[2]
                if st_stamp is not None:
                    stamp_age = time.time() - st_stamp
                    self.stamp_ages.append(stamp_age)
                    if self._age_from_stamp and stamp_age > age:
                        age = stamp_age
            cmd = self.core.update_values(
                sp_pos, sp_vel, None, sp_age, sp_stamp, q, qd, age, st_stamp, dt, sp_eff
            )
            self.last = cmd
        if cmd.state != ControllerState.ENABLED and any(e != 0.0 for e in cmd.efforts):
            self.nonzero_while_disabled += 1  # the core guarantees zeros; count, never hide
            efforts = [0.0] * 6
        else:
            efforts = list(cmd.efforts)
        # Serialized directly: building a JointState and reading the ROS clock each cycle costs
        # more than the control law. Stamp: system time (this node uses no sim time).
        self.pub.publish(self._encoder.encode(time.time_ns(), (), (), efforts))
        return efforts

    # ------------------------------------------------------------------ services
    def _call_bridge(self, client: Any, request: Any, then: Any = None) -> None:
        if not self._bridge:
            return
        if not client.service_is_ready():
            self.get_logger().warning(
                f"{client.srv_name} is not available", throttle_duration_sec=2
            )
            return
        future = client.call_async(request)
        if then is not None:
            future.add_done_callback(lambda f: then())

    def _request(self, what: str) -> None:
        self.pub_requests.publish(String(data=what))

    def _srv_enable(self, req: SetBool.Request, res: SetBool.Response) -> SetBool.Response:
        """Enable: answered once the outcome is known. Accepted → the bridge's reset (a target
        reboot, old faults acknowledged) → ENABLED (fresh feedback, setpoint near the position)
        or refused with the reason within enable_timeout → only then the bridge's enable; a
        refusal there disables again. Disable: at once, and the bridge follows."""
        with self.lock:
            ok, message = self.core.enable() if req.data else self.core.disable()
        self._request("enable" if req.data else "disable")
        if not req.data:
            self._bridge_enabled = False
            self._call_bridge(self._cli_enable, SetBool.Request(data=False))
            res.success, res.message = ok, message
            return res
        if not ok:
            res.success, res.message = False, message
            return res
        notes = []
        # Waited for, not just looked up: on a loaded machine DDS discovery can take seconds,
        # and a bridge not yet discovered would be taken for none (ENABLED, the target not).
        bridge = self._bridge and self._cli_enable.wait_for_service(
            timeout_sec=BRIDGE_DISCOVERY_TIMEOUT
        )
        if bridge:
            self._call_and_wait(self._cli_reset, Trigger.Request(), 1.0)
        elif self._bridge:
            notes.append(
                f"no hil_bridge is running (/hexa/hil_bridge/enable not found within "
                f"{BRIDGE_DISCOVERY_TIMEOUT:g} s): the drives' own enable is yours"
            )
        state, reason = self._wait_enabled(self.config.enable_timeout + 1.0)
        if state != ControllerState.ENABLED:
            res.success, res.message = False, f"{state.value}: {reason}"
            return res
        if bridge:
            self._bridge_enabled = True
            answer = self._call_and_wait(self._cli_enable, SetBool.Request(data=True), 1.0)
            if answer is None or not answer.success:
                with self.lock:
                    self.core.disable()
                self._request("disable")
                self._bridge_enabled = False
                why = "no answer within 1 s" if answer is None else answer.message
                res.success, res.message = False, f"the hil_bridge refused to enable: {why}"
                return res
            notes.append(f"hil_bridge: {answer.message}")
        res.success = True
        res.message = "; ".join([f"ENABLED: {reason}", *notes])
        return res

    def _wait_enabled(self, timeout: float) -> tuple[ControllerState, str]:
        """The state once it has left ENABLING (or after ``timeout``), with its reason."""
        end = time.monotonic() + timeout
        while True:
            with self.lock:
                state, reason = self.core.state, self.core.reason
            if state != ControllerState.ENABLING or time.monotonic() > end:
                return state, reason
            time.sleep(0.002)

    def _call_and_wait(self, client: Any, request: Any, timeout: float) -> Any:
        """A bridge service's answer (None: none within ``timeout``); this node's executor
        takes it while the enable thread waits here."""
        future = client.call_async(request)
        end = time.monotonic() + timeout
        while not future.done() and time.monotonic() < end:
            time.sleep(0.002)
        return future.result() if future.done() else None

    def _active(self) -> bool:
        with self.lock:
            return self.core.state in (ControllerState.ENABLING, ControllerState.ENABLED)

    def _follow_bridge(self) -> None:
        """Executor timer: when the controller leaves ENABLING/ENABLED by itself (enable refused,
        a fault, an e-stop), the bridge it enabled follows, so the target never stays ENABLED
        (brake released, zero torque) under a controller that does not command it. Publishes
        the state on a change."""
        self._publish_state()
        if not self._bridge_enabled or self._active():
            return
        self._bridge_enabled = False
        with self.lock:
            estop = self.core.state == ControllerState.ESTOP
        if estop:
            self._call_bridge(self._cli_estop, Trigger.Request())
        else:
            self._call_bridge(self._cli_enable, SetBool.Request(data=False))

    def _publish_state(self) -> None:
        """Publish and log the state on a change (a FAULT or an e-stop as a warning, with its
        reason: the first thing to read when the drives stopped)."""
        with self.lock:
            state = self.core.state
            text = f"{state.name}: {self.core.reason}"
        if text != self._published_state:
            self._published_state = text
            self.pub_state.publish(String(data=text))
            if state in (ControllerState.FAULT, ControllerState.ESTOP):
                self.get_logger().warning(text)
            else:
                self.get_logger().info(text)

    def _srv_estop(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        with self.lock:
            res.success, res.message = self.core.estop()
        self._request("estop")
        self._bridge_enabled = False
        self._call_bridge(self._cli_estop, Trigger.Request())
        return res

    def _srv_reset(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        with self.lock:
            res.success, res.message = self.core.reset()
        self._request("reset")
        if res.success:
            self._call_bridge(self._cli_reset, Trigger.Request())
        return res

    # ------------------------------------------------------------------ diagnostics
    def _diagnostics(self) -> None:
        with self.lock:
            cmd = self.last
            extra = self.core.diagnostics()
        # numpy: sorting 5000 samples takes ~20 µs (sorted() on lists: ~500 µs, all of it with
        # the GIL held, so the cycle thread waited that long once per diagnostics period).
        p = np.sort(self.periods.recent(STATS_WINDOW))
        e = np.sort(self.exec_times.recent(STATS_WINDOW))
        a = np.sort(self.stamp_ages.recent(STATS_WINDOW))

        def pct(v: np.ndarray, q: float) -> float:
            return round(float(v[min(len(v) - 1, int(q * len(v)))]) * 1e6, 1) if len(v) else -1.0

        d = DiagnosticStatus()
        d.name = "hexa/controller"
        d.hardware_id = "controller"
        state = cmd.state if cmd is not None else ControllerState.DISABLED
        if state in (ControllerState.FAULT, ControllerState.ESTOP):
            d.level = DiagnosticStatus.ERROR
        else:
            d.level = DiagnosticStatus.OK
        d.message = f"{state.name}: {cmd.reason if cmd is not None else 'starting'}"
        vals: dict[str, Any] = {
            "state": state.name,
            "rate_hz": self.config.rate_hz,
            "period_p50_us": pct(p, 0.5),
            "period_p99_us": pct(p, 0.99),
            "period_max_us": pct(p, 1.0),
            "overruns": self.overruns,
            "exec_p50_us": pct(e, 0.5),
            "exec_max_us": pct(e, 1.0),
            # how old the drive states are by their stamps (CAN receive time) when used
            "feedback_stamp_age_p50_us": pct(a, 0.5),
            "feedback_stamp_age_p99_us": pct(a, 0.99),
            "feedback_stamp_age_max_us": pct(a, 1.0),
            "rejected_inputs": self.rejected_inputs,
            "nonzero_while_disabled": self.nonzero_while_disabled,
            "loop_scheduling": self.loop_scheduling,
            # who runs the cycle: this node's own thread, or the all-in-one runner's host cycle
            "loop": "host_cycle" if self.host_cycle else "controller_loop",
        }
        if cmd is not None:
            for name, fe in zip(JOINT_NAMES, cmd.following_error, strict=True):
                vals[f"following_error_{name}_mrad"] = (
                    round(fe * 1e3, 4) if math.isfinite(fe) else fe
                )
        vals.update({k: v for k, v in extra.items() if k not in vals})
        d.values = [KeyValue(key=str(k), value=str(v)) for k, v in vals.items()]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [d]
        self.pub_diag.publish(arr)

    def shutdown(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._enable_thread.join(timeout=2.0)
        self._enable_executor.shutdown()
        self._enable_node.destroy_node()


def _make_node() -> ControllerNode:
    node = ControllerNode()
    configure_process()  # after run_node's own switch interval, with the node's objects frozen
    return node


def main(args: list[str] | None = None) -> int:
    return run_node(
        _make_node,
        args,
        name="controller",
        config_errors=(ControllerConfigError, ValueError, TypeError),
        stop=lambda node: node.shutdown(),
    )


if __name__ == "__main__":
    sys.exit(main())
