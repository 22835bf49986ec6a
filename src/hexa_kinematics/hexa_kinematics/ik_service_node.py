"""``ik_service``: pose goals from other ROS nodes -> validated, time-parameterised drive setpoints.

A thin node around the ROS-free core (:mod:`hexa_kinematics.motion`, :func:`inverse`,
:func:`forward`):

- services ``/hexa/solve_ik`` (hexa_msgs_py/SolveIK) and ``/hexa/solve_fk`` (SolveFK);
- goals ``/hexa/goal_pose`` (geometry_msgs/PoseStamped) and ``/hexa/goal_path`` (nav_msgs/Path,
  pose stamps = arrival times: relative to the path's header stamp, or, when that is zero, seconds
  from receipt; a zero pose stamp = as soon as the limits allow; the motion stops at corners), and
  ``/hexa/goal_trajectory`` (nav_msgs/Path, every pose with its time, same time rules: followed
  smoothly through every pose, see :mod:`hexa_kinematics.timed_path`). Frame ``hexa_base`` or
  empty;
- ``/hexa/drive_setpoints`` (sensor_msgs/JointState, position + velocity + effort: the drive
  torques of the motion, N·m, from the plan) streamed at ``control_rate`` from a thread sleeping
  to absolute deadlines (rclpy timers drop ticks); when idle it holds the last setpoint, with
  the gravity torque of its pose;
- the payload (parameters ``payload_*``, settable at run time) and ``/hexa/check_payload``
  (hexa_msgs_py/CheckPayload): :mod:`.ik_dynamics`; every goal's torques are checked against
  the drive limits before it is accepted (:mod:`.torque_plans`);
- actions ``/hexa/move_to_pose`` (hexa_msgs_py/MoveToPose) and ``/hexa/follow_path``
  (FollowPath): the same goals with feedback, cancel (a braking stop) and a result that says how
  the goal ended and what was measured;
- ``/hexa/goal_status`` (actionlib_msgs/GoalStatus: ACTIVE = accepted, REJECTED with the reason in
  ``text``, SUCCEEDED = the measured pose came within the tolerance, PREEMPTED = a newer goal or
  canceled, ABORTED with the reason), for topic and action goals alike: with ``confirm_arrival``
  every end is decided by :class:`~hexa_kinematics.goal_outcome.GoalOutcomes` from the FK of
  ``/hexa/drive_states`` and ``/hexa/controller/state``;
- state estimation: ``/hexa/drive_states`` -> ``/hexa/platform_pose`` (PoseStamped, FK warm-started
  from the last solution) and ``/hexa/markers`` (visualization_msgs/MarkerArray);
- ``/diagnostics``: loop statistics, goals, FK health.

A rejected goal never changes the setpoint stream: every sample of a motion is checked before the
first one is sent.
"""

from __future__ import annotations

import functools
import queue
import struct
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from actionlib_msgs.msg import GoalStatus
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from hexa_msgs_py.srv import SolveFK, SolveIK
from hexa_runtime.deadline import run_at_rate
from hexa_runtime.joint_state_cdr import JointStateDecoder, JointStateEncoder
from hexa_runtime.params import ParameterError, declare_parameters
from hexa_runtime.ros_main import run_node

from .errors import KinematicsError
from .forward import forward, forward_all
from .geometry import JOINT_NAMES
from .goal_outcome import GoalOutcomes, Outcome, OutcomeCode
from .goal_stream import GoalEvent, GoalStatusCode, GoalStream, Setpoint
from .ik_actions import GoalActions
from .ik_dynamics import IkDynamics
from .ik_service_config import PARAMETERS, ConfigError, read_config
from .inverse import inverse
from .jacobian import condition_number
from .path_cdr import PathCdrError, decode_waypoints, path_header, path_pose_count
from .planner_pool import PlannerPool
from .pose import Pose
from .ros_messages import markers, pose_from_msg, pose_stamped_cdr, pose_to_msg

__all__ = [
    "PARAMETERS", "ConfigError", "IkServiceNode", "main",
    "markers", "pose_from_msg", "pose_stamped_cdr", "pose_to_msg",  # (moved to ros_messages)
]  # fmt: skip

_STAMP = struct.Struct("<iI")  #: a message's header stamp (sec, nanosec) after the CDR header


class IkServiceNode(Node):
    """The ik_service node. ``host_cycle=True`` (the all-in-one runner's fused cycle,
    :class:`~hexa_runtime.host_cycle.HostCycle`): no streaming thread and no drive-state
    subscription; the outside cycle calls :meth:`step` at ``control_rate`` and hands the drive
    states over (:meth:`feed_drive_states`). The setpoints are published either way."""

    def __init__(self, *, host_cycle: bool = False, **kwargs: Any) -> None:
        super().__init__("ik_service", **kwargs)
        self.host_cycle = host_cycle
        try:
            values = declare_parameters(self, PARAMETERS)
        except ParameterError as exc:  # ROS refused a value: the node's own error type
            raise ConfigError(str(exc)) from None
        config = read_config(values)
        self.geometry, self.limits, self.rate = config.geometry, config.limits, config.rate
        # The goal logic and the setpoint state: ROS-free (regress runs the same core).
        self.planner_pool: PlannerPool | None = None
        if self.get_parameter("plan_in_subprocess").value:
            self.planner_pool = PlannerPool()
        self.stream = GoalStream(
            self.geometry, self.limits, self.rate, self.planner_pool, clock=time.monotonic
        )
        self.lock = self.stream.lock
        #: the payload (parameters payload_*, set at run time too) and /hexa/check_payload
        self.dynamics = IkDynamics(self, config)
        #: how goals end, from the measured pose (None: confirm_arrival off, the stream decides)
        self.outcomes = GoalOutcomes(config.arrival) if config.arrival is not None else None
        self.fk_pose: Pose | None = None
        self.fk_angles: list[float] | None = None
        self.fk_failures = 0
        self.fk_last_error = "none"
        self.periods: list[float] = []
        self.missed_ticks = 0

        # History 100: a reader stalled for up to 0.2 s (e.g. the recorder) loses nothing.
        self.pub_sp = self.create_publisher(JointState, "/hexa/drive_setpoints", 100)
        self._setpoint_encoder = JointStateEncoder(JOINT_NAMES)  # CDR bytes: the hot path
        self._state_decoder = JointStateDecoder(JOINT_NAMES)  # drive states: the fast path
        # History 1000: a client that reads slowly still gets every status of a goal flood.
        self.pub_status = self.create_publisher(GoalStatus, "/hexa/goal_status", 1000)
        self.pub_pose = self.create_publisher(PoseStamped, "/hexa/platform_pose", 100)
        self.pub_markers = self.create_publisher(MarkerArray, "/hexa/markers", 2)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_service(SolveIK, "/hexa/solve_ik", self._srv_ik)
        self.create_service(SolveFK, "/hexa/solve_fk", self._srv_fk)
        self.create_service(Trigger, "/hexa/ik_service/hold_measured", self._srv_hold_measured)
        # The controller's state (latched): goals end when it leaves ENABLED.
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(String, "/hexa/controller/state", self._on_controller, latched)
        self._hold_first = bool(self.get_parameter("hold_first_feedback").value)
        self.held_measured = 0  #: times the held pose was set from the measured drives
        #: the controller is heard DISABLED, FAULT or ESTOP: while idle, every measured pose is
        #: held (the setpoint never drifts from the drives while nothing follows it)
        self._follow_drives = False
        # Deep queues: a burst of goals must not be dropped before it is answered.
        # Paths raw: their bytes are decoded on the goal thread (path_cdr), not here.
        self.create_subscription(PoseStamped, "/hexa/goal_pose", self._on_goal_pose, 1000)
        self.create_subscription(Path, "/hexa/goal_path", self._on_goal_path, 100, raw=True)
        self.create_subscription(
            Path, "/hexa/goal_trajectory", self._on_goal_trajectory, 100, raw=True
        )
        # Raw: deserialized only for the states that are used (platform_pose_rate).
        if not host_cycle:
            self.create_subscription(
                JointState, "/hexa/drive_states", self.feed_drive_states, 10, raw=True
            )
        self.create_timer(float(self.get_parameter("diagnostics_period").value), self._diagnostics)
        self._pose_period = config.pose_period
        self._next_pose = 0.0
        marker_rate = float(self.get_parameter("marker_rate").value)
        if marker_rate > 0:
            self.create_timer(1.0 / marker_rate, self._markers)
        self._stop = threading.Event()
        # Goals are planned on a thread of their own, in order, from a bounded queue: the
        # subscriptions only take them in, so a goal is never lost in a full DDS queue while
        # another is planned, and each one gets a status (a full queue: REJECTED "busy").
        self.goal_queue_size = config.goal_queue_size
        self.max_path_poses = config.max_path_poses
        self._goals: queue.Queue[Callable[[float], list[Any]]] = queue.Queue(self.goal_queue_size)
        self.goals_busy = 0  #: goals refused because the queue was full
        # MoveToPose and FollowPath, on a node and executor thread of their own (ik_actions)
        self.actions = GoalActions(self)
        self._goal_thread = threading.Thread(target=self._plan_goals, name="ik_goals", daemon=True)
        self._goal_thread.start()
        self._last_step: float | None = None
        self._thread: threading.Thread | None = None
        if not host_cycle:
            self._thread = threading.Thread(target=self._stream_loop, name="ik_stream", daemon=True)
            self._thread.start()

    @property
    def counts(self) -> dict[str, int]:
        return self.stream.counts

    @property
    def first_setpoint_latency(self) -> list[float]:
        return self.stream.first_setpoint_latency

    # ------------------------------------------------------------------ streaming thread
    def _stream_loop(self) -> None:
        # wall time read with `now`: the stamp is the time the setpoint is for
        run_at_rate(self.rate, self._stop, lambda now: self.step(now, time.time_ns()),
                    self.count_missed)  # fmt: skip

    def count_missed(self, missed: int) -> None:
        """Ticks skipped (the stream's own thread, or the host cycle)."""
        self.missed_ticks += missed

    def step(self, now: float, wall_ns: int) -> Setpoint | None:
        """One streaming tick at ``now`` (monotonic s; ``wall_ns`` the system time of the same
        instant): publish the setpoint and the goal events, and return the setpoint. The period
        counts into the diagnostics. Never raises: a failed tick is logged and returns None."""
        last = self._last_step
        if last is not None and len(self.periods) < 100_000:
            self.periods.append(now - last)
        self._last_step = now
        try:
            sp = self._tick(now, wall_ns)
            if self.outcomes is not None and self.outcomes.goal_id:
                self._finish(self.outcomes.check(now))
            return sp
        except Exception as exc:  # noqa: BLE001 - the stream must never die
            self.get_logger().error(f"setpoint tick failed: {exc!r}", throttle_duration_sec=1.0)
            return None

    def _tick(self, now: float, wall_ns: int | None = None) -> Setpoint:
        sp = self.stream.tick(now)
        # Stamp: the system time (this node uses no sim time) of `now`, the instant the setpoint
        # is sampled for; the controller aligns it with the feedback's stamp. Published as CDR
        # bytes (joint_state_cdr): rclpy's message conversion would hold the GIL ~25 µs more.
        ns = time.time_ns() if wall_ns is None else wall_ns
        self.pub_sp.publish(self._setpoint_encoder.encode(ns, sp.angles, sp.velocity, sp.effort))
        self._publish_events(sp.events)
        return sp

    # ------------------------------------------------------------------ goals
    def _publish_events(self, events: Any) -> None:
        """The stream's goal events. With confirm_arrival, ACTIVE is published at once and a
        goal's end only when :class:`GoalOutcomes` decides it from the measured pose; without,
        every event is published as it is (SUCCEEDED = the last setpoint was sent)."""
        outcomes = self.outcomes
        for ev in events:
            if outcomes is None or ev.status == GoalStatusCode.ACTIVE:
                self._publish_status(ev.goal_id, ev.stamp, ev.status, ev.text)
            if outcomes is not None:
                self._finish(outcomes.stream_event(ev, time.monotonic()))
            elif ev.status != GoalStatusCode.ACTIVE:
                self.actions.complete(ev.goal_id, _event_outcome(ev))

    def _finish(self, outcomes: list[Outcome]) -> None:
        """Goals that ended: their status, their action's result; a goal that nothing follows
        any more (the controller left ENABLED, the feedback stopped) stops the setpoints."""
        for o in outcomes:
            self._publish_status(o.goal_id, o.stamp, o.status, o.text)
            if o.code in (OutcomeCode.CONTROLLER, OutcomeCode.FEEDBACK_LOST):
                self.stream.halt(o.goal_id)
                if o.code == OutcomeCode.CONTROLLER:
                    self._hold_measured()  # the setpoint stays on the drives
            self.actions.complete(o.goal_id, o)

    def _publish_status(self, goal_id: str, stamp: Any, status: int, text: str) -> None:
        m = GoalStatus()
        m.goal_id.id = goal_id
        if stamp is not None:
            m.goal_id.stamp = stamp
        m.status = int(status)
        m.text = text
        if status in (GoalStatusCode.REJECTED, GoalStatusCode.ABORTED):
            word = "rejected" if status == GoalStatusCode.REJECTED else "aborted"
            self.get_logger().warning(f"goal {goal_id} {word}: {text}", throttle_duration_sec=0.5)
        self.pub_status.publish(m)

    def submit(
        self,
        kind: str,
        stamp: Any,
        job: Callable[[float], list[Any]],
        taken: Callable[[list[Any]], None] | None = None,
    ) -> None:
        """Queue ``job(now) -> events`` for the goal thread; a full queue rejects at once, and
        so does a controller heard in any state but ENABLED (confirm_arrival). ``taken(events)``
        sees the goal's events before they are published (an action registers its id)."""

        def run(now: float) -> list[Any]:
            refusal = self.outcomes.refusal() if self.outcomes is not None else ""
            events = self.stream.reject(kind, stamp, refusal) if refusal else job(now)
            if taken is not None:
                taken(events)
            return events

        try:
            self._goals.put_nowait(run)
        except queue.Full:
            self.goals_busy += 1
            events = self.stream.reject(
                kind, stamp,
                f"busy: {self.goal_queue_size} goals are waiting to be planned (parameter "
                "goal_queue_size); send this one again later",
            )  # fmt: skip
            if taken is not None:
                taken(events)
            self._publish_events(events)

    def cancel_goal(self, goal_id: str) -> None:
        """Stop the goal smoothly where it is (planned on the goal thread; at once when that
        queue is full)."""
        try:
            self._goals.put_nowait(functools.partial(self._cancel, goal_id))
        except queue.Full:
            self._publish_events(self._cancel(goal_id, time.monotonic()))

    def _cancel(self, goal_id: str, now: float) -> list[Any]:
        if self.outcomes is not None:
            self.outcomes.canceling(goal_id)
        if self.stream.cancel(now, goal_id):
            return self.stream.take_canceled()  # [] while it stops: its end comes as an event
        # not moving any more (its setpoints had ended): it ends now
        text = "canceled after its last setpoint"
        if self.outcomes is not None:
            self._finish(self.outcomes.end(goal_id, OutcomeCode.CANCELED, text))
        else:
            self.actions.complete(
                goal_id, Outcome(goal_id, None, OutcomeCode.CANCELED, text, None, -1.0, -1.0)
            )
        return []

    def _on_controller(self, msg: String) -> None:
        """/hexa/controller/state: goals end when it leaves ENABLED; while it is DISABLED (or
        in FAULT, ESTOP) and no goal runs, the setpoint follows the measured drives."""
        if self.outcomes is None:
            return
        self._finish(self.outcomes.controller(msg.data, time.monotonic()))
        state = msg.data.partition(":")[0].strip()
        self._follow_drives = state in ("DISABLED", "FAULT", "ESTOP")
        if self._follow_drives and not self.stream.moving:
            self._hold_measured()

    def _plan_goals(self) -> None:
        while not self._stop.is_set():
            try:
                job = self._goals.get(timeout=0.1)
            except queue.Empty:
                continue
            try:
                # now: planning starts from the setpoint the stream sends next, at this moment
                self._publish_events(job(time.monotonic()))
            except Exception as exc:  # noqa: BLE001 - the goal thread must never die
                if not self._stop.is_set():
                    self.get_logger().error(f"goal handling failed: {exc!r}")

    def _on_goal_pose(self, msg: PoseStamped) -> None:
        p, o = msg.pose.position, msg.pose.orientation
        position, orientation = (p.x, p.y, p.z), (o.x, o.y, o.z, o.w)
        frame_id, stamp = msg.header.frame_id, msg.header.stamp
        self.submit(
            "pose", stamp,
            lambda now: self.stream.pose_goal(
                now, position, orientation, frame_id=frame_id, stamp=stamp
            ),
        )  # fmt: skip

    def _on_goal_path(self, data: bytes) -> None:
        self._path_goal("path", data, self.stream.path_goal)

    def _on_goal_trajectory(self, data: bytes) -> None:
        self._path_goal("trajectory", data, self.stream.trajectory_goal)

    def _path_goal(self, kind: str, data: bytes, plan: Any) -> None:
        """A Path goal as its CDR bytes: counted here, decoded and planned on the goal thread
        (rclpy's deserialization took 0.5 s for 10,000 poses, here with the GIL held)."""
        try:
            (sec, nanosec, frame_id), n = path_header(data), path_pose_count(data)
        except PathCdrError as exc:
            self._publish_events(self.stream.reject(kind, None, f"the {kind} is unreadable: {exc}"))
            return
        stamp = Time(sec=sec, nanosec=nanosec)
        if n > self.max_path_poses:
            self._publish_events(
                self.stream.reject(
                    kind, stamp,
                    f"the {kind} has {n} poses; at most {self.max_path_poses} are allowed "
                    "(parameter max_path_poses)",
                )
            )  # fmt: skip
            return

        def job(now: float) -> list[Any]:
            # decoded, checked and planned where the planner runs (a worker process)
            return plan(
                now, functools.partial(decode_waypoints, data), frame_id=frame_id,
                path_stamp=sec + nanosec * 1e-9, stamp=stamp,
            )  # fmt: skip

        self.submit(kind, stamp, job)

    # ------------------------------------------------------------------ services
    def _srv_ik(self, req: SolveIK.Request, res: SolveIK.Response) -> SolveIK.Response:
        try:
            pose = pose_from_msg(req.pose)
            if len(req.reference) == 0:
                with self.lock:
                    ref: Any = self.stream.angles
            else:
                ref = list(req.reference)
            q = inverse(self.geometry, pose, ref)
            res.positions = [float(v) for v in q]
            res.condition_number = float(condition_number(self.geometry, pose, q))
            res.success, res.message = True, ""
        except Exception as exc:  # noqa: BLE001
            res.success, res.message = False, str(exc) or type(exc).__name__
        return res

    def _srv_fk(self, req: SolveFK.Request, res: SolveFK.Response) -> SolveFK.Response:
        try:
            q = [float(v) for v in req.positions]
            seed = pose_from_msg(req.seed) if req.use_seed else (self.fk_pose or self.stream.pose)
            pose = forward(self.geometry, q, seed)
            res.pose = pose_to_msg(pose)
            res.assembly_modes = [pose_to_msg(m) for m in forward_all(self.geometry, q)]
            res.success, res.message = True, ""
        except Exception as exc:  # noqa: BLE001
            res.success, res.message = False, str(exc) or type(exc).__name__
        return res

    # ------------------------------------------------------------------ state estimation
    def feed_drive_states(self, data: bytes) -> None:
        """A /hexa/drive_states message (CDR bytes); FK at ``platform_pose_rate``."""
        if self._pose_period > 0.0:
            now = time.monotonic()
            if now < self._next_pose:
                return
            self._next_pose = max(self._next_pose + self._pose_period, now - self._pose_period)
        fast = self._state_decoder.decode(data)
        if fast is not None:  # the common layout: no message objects (the same result)
            sec, nanosec = _STAMP.unpack_from(data, 4)
            self._fk_update([float(v) for v in fast[0]], sec, nanosec)
            return
        try:
            msg = deserialize_message(data, JointState)
        except Exception:  # noqa: BLE001 - not a JointState: counted like a failed FK
            self.fk_failures += 1
            self.fk_last_error = "drive state could not be deserialized"
            return
        self._on_drive_states(msg)

    def _on_drive_states(self, msg: JointState) -> None:
        try:
            by = dict(zip(msg.name, msg.position, strict=True))
            q = [float(by[n]) for n in JOINT_NAMES]
        except (KeyError, ValueError) as exc:
            self.fk_failures += 1
            self.fk_last_error = f"FK failed: {exc}"
            return
        self._fk_update(q, msg.header.stamp.sec, msg.header.stamp.nanosec)

    def _fk_update(self, q: list[float], sec: int, nanosec: int) -> None:
        """FK of drive angles ``q`` (JOINT_NAMES order), published with that header stamp."""
        try:
            pose = forward(self.geometry, q, self.fk_pose)
        except (KeyError, ValueError, KinematicsError) as exc:
            self.fk_failures += 1
            self.fk_last_error = f"FK failed: {exc}"
            return
        if self.fk_pose is not None:
            jump = pose.distance(self.fk_pose)[0]
            limit = float(self.get_parameter("fk_max_jump").value)
            if jump > limit:
                self.fk_failures += 1
                self.fk_last_error = (
                    f"branch jump: the FK estimate moved {jump * 1000:.2f} mm in one sample "
                    f"(bound {limit * 1000:.2f} mm); estimate not published"
                )
                self.fk_pose = None  # re-acquire from the next sample, warm-started from nothing
                return
        with self.lock:  # read together by the executor thread (_hold_measured, _markers)
            self.fk_pose = pose
            self.fk_angles = q
        if self._hold_first and self.held_measured == 0 and self.stream.counts["accepted"] == 0:
            self._hold_measured()
        elif self._follow_drives and not self.stream.moving:
            self.stream.hold_at(q, pose)  # nothing follows the setpoint: it stays on the drives
        self.pub_pose.publish(pose_stamped_cdr(sec, nanosec, pose))
        if self.outcomes is not None and self.outcomes.goal_id:
            self._finish(self.outcomes.measured(pose, time.monotonic()))

    def _hold_measured(self) -> tuple[bool, str]:
        with self.lock:
            angles, pose = self.fk_angles, self.fk_pose
        if angles is None or pose is None:
            return False, "no drive state (with a valid FK) received yet"
        if not self.stream.hold_at(angles, pose):
            return False, "a goal is being followed: hold_measured works only while idle"
        self.held_measured += 1
        p = pose.position
        text = f"holding the measured pose ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m"
        self.get_logger().info(text)
        return True, text

    def _srv_hold_measured(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        res.success, res.message = self._hold_measured()
        return res

    # ------------------------------------------------------------------ markers, diagnostics
    def _markers(self) -> None:
        if self.pub_markers.get_subscription_count() == 0:
            return  # nobody looks: no GIL time spent on building them (control shares it)
        g = self.geometry
        with self.lock:
            angles = (
                list(self.fk_angles) if self.fk_angles is not None else list(self.stream.angles)
            )
            pose = self.fk_pose or self.stream.pose
        self.pub_markers.publish(markers(g, pose, angles, self.get_clock().now().to_msg()))

    def _diagnostics(self) -> None:
        p = sorted(self.periods[-5000:])
        d = DiagnosticStatus()
        d.name = "hexa/ik_service"
        d.hardware_id = "ik_service"
        if self.fk_failures and self.fk_last_error != "none":
            d.level, d.message = DiagnosticStatus.WARN, self.fk_last_error
        else:
            d.level, d.message = DiagnosticStatus.OK, "streaming"
        vals = {
            "control_rate_hz": self.rate,
            "period_p50_us": round(p[len(p) // 2] * 1e6, 1) if p else -1,
            "period_p99_us": round(p[int(0.99 * (len(p) - 1))] * 1e6, 1) if p else -1,
            "period_max_us": round(p[-1] * 1e6, 1) if p else -1,
            "missed_ticks": self.missed_ticks,
            "goals_accepted": self.counts["accepted"],
            "goals_rejected": self.counts["rejected"],
            "goals_reached": self.counts["reached"],
            "goals_preempted": self.counts["preempted"],
            "goals_waiting": self._goals.qsize(),
            "goals_busy": self.goals_busy,
            "held_measured": self.held_measured,
            "last_rejection": self.stream.last_reject,
            "fk_failures": self.fk_failures,
            "fk_last_error": self.fk_last_error,
            "moving": self.stream.moving,
            "payload_kg": self.dynamics.model.inertia.payload.mass,
        }
        d.values = [KeyValue(key=k, value=str(v)) for k, v in vals.items()]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [d]
        self.pub_diag.publish(arr)

    def shutdown(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._goal_thread.join(timeout=5.0)  # a goal being planned ends first
        if self.planner_pool is not None:
            self.planner_pool.close()
        self.actions.close()


def _event_outcome(ev: GoalEvent) -> Outcome:
    """A stream event's end without measuring (confirm_arrival off): the setpoints decide."""
    if ev.status == GoalStatusCode.SUCCEEDED:
        code, text = OutcomeCode.REACHED, f"{ev.text} (setpoints sent; arrival not measured)"
    elif ev.status == GoalStatusCode.PREEMPTED:
        canceled = ev.text.startswith("canceled")
        code, text = (OutcomeCode.CANCELED if canceled else OutcomeCode.PREEMPTED), ev.text
    else:
        code, text = OutcomeCode.REJECTED, ev.text
    return Outcome(ev.goal_id, ev.stamp, code, text, None, -1.0, -1.0)


def main(args: list[str] | None = None) -> int:
    return run_node(
        IkServiceNode,
        args,
        name="ik_service",
        config_errors=(ConfigError, KinematicsError, ValueError),
        stop=lambda node: node.shutdown(),
    )


if __name__ == "__main__":
    sys.exit(main())
