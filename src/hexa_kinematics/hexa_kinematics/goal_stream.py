"""Goals in, a stream of drive setpoints out: the ROS-free core of the ``ik_service`` node.

:class:`GoalStream` owns the setpoint the mechanism is given: it validates and plans pose and
path goals (:func:`~hexa_kinematics.motion.plan_motion`, :func:`~hexa_kinematics.motion.plan_path`,
every sample checked before the first is sent), and :meth:`GoalStream.tick` returns the setpoint
of the moment. Every call takes ``now`` (seconds on any monotonic clock), so the node calls it
from its real-time thread and ``regress`` calls it in lockstep with a bag's recorded times; the
only clock it reads is one it is given, when a planned motion is installed (below).
Thread-safe: goals may arrive on one thread while another ticks.

Goal life cycle, as :class:`GoalEvent` values (the codes of actionlib_msgs/GoalStatus):
ACTIVE (accepted; ``text`` gives duration and samples, ``target`` the last pose), REJECTED
(``text`` is the reason; the stream is unchanged), SUCCEEDED (the last sample was sent: the
setpoints have arrived, which says nothing about the drives; :mod:`.goal_outcome` decides from
the measured pose), PREEMPTED (a newer goal took over, the new motion starting from the setpoint
about to be sent, with its velocity; or, with ``text`` "canceled: ...", the stop that
:meth:`GoalStream.cancel` planned has ended). :meth:`GoalStream.halt` ends a motion at once.

Trajectory goals (:meth:`GoalStream.trajectory_goal`): every pose has its time and the motion
passes through all of them smoothly, without stopping.

Path goals: each pose's stamp is its arrival time, relative to the path's stamp, or, when the
path's stamp is zero, seconds after receipt; a zero pose stamp means "as soon as the limits
allow". Frames: ``hexa_base`` or empty (there is no tf).

Planning takes time (20-150 ms in the worker process, seconds on a loaded machine where the
worker, at the lowest priority, gets little CPU). A motion is planned from the stream's state at
the goal's ``now``. Given the clock of ``now`` (``clock=``, the node's monotonic clock), the
stream starts the motion when it is installed, not when the goal came: a motion planned from
rest starts at its first sample, and one planned from a moving stream is entered where its plan
began if the point it would be at now is within :data:`MAX_ENTRY_JUMP` of where the stream has
got to meanwhile, and planned again from there if not (entered part-way, a motion would jump by
the difference, and the controller faults on a setpoint jump). Without a clock (lockstep,
regress: planning takes no time on their clocks) a motion starts at ``now``.
"""

from __future__ import annotations

import enum
import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from .dynamics.feasibility import TorqueCheck
from .dynamics.virtual_work import gravity_torques
from .errors import KinematicsError
from .geometry import Geometry
from .goal_plans import (  # FRAME and Waypoint are this module's API too
    FRAME,
    Waypoint,
    braking_pose,
    check_frame,
    check_reachable,
    plan_pose_goal,
    plan_stop,
    plan_waypoints,
)
from .inverse import inverse
from .motion import MotionLimits, Trajectory
from .pose import Pose

__all__ = ["FRAME", "GoalEvent", "GoalStatusCode", "GoalStream", "Setpoint", "Waypoint"]

_T = TypeVar("_T")
MAX_GOAL_DURATION = 3600.0  #: s, the longest ``min_duration`` a pose goal may ask for
#: rad: a motion planned from a moving stream is entered where its plan began; the point it
#: would then be at now must be within this of the setpoint the stream has got to meanwhile, or
#: it is planned again from there (the controller faults on a step of 0.15 rad; 20 mrad is a
#: kink it follows)
MAX_ENTRY_JUMP = 0.02
PLAN_ATTEMPTS = 3  #: plans of one goal at most (then it is rejected: the machine is too slow)


class GoalStatusCode(enum.IntEnum):
    """The codes of actionlib_msgs/GoalStatus that hexa uses."""

    ACTIVE = 1
    PREEMPTED = 2
    SUCCEEDED = 3
    ABORTED = 4
    REJECTED = 5


@dataclass(frozen=True)
class GoalEvent:
    goal_id: str
    stamp: Any  #: the goal's header stamp, passed through untouched (None: none)
    status: GoalStatusCode
    text: str
    target: Pose | None = None  #: the motion's last pose (ACTIVE events)


@dataclass(frozen=True)
class Setpoint:
    angles: tuple[float, ...]  #: rad, drives in JOINT_NAMES order
    velocity: tuple[float, ...]  #: rad/s
    pose: Pose
    events: tuple[GoalEvent, ...]  #: goals that ended with this tick (SUCCEEDED)
    effort: tuple[float, ...] = ()  #: N·m at the drive shaft (empty: the stream has no dynamics)


class GoalStream:
    """Setpoint state plus the goal logic (see the module docstring)."""

    def __init__(
        self,
        geometry: Geometry,
        limits: MotionLimits,
        rate: float,
        planner: Callable[..., Trajectory] | None = None,
        clock: Callable[[], float] | None = None,
        torque: TorqueCheck | None = None,
    ) -> None:
        #: the clock of ``now`` (e.g. time.monotonic), read when a planned motion is installed
        #: (see the module docstring); None: motions start at the ``now`` of their goal
        self.clock = clock
        #: ``planner(function, *args, **kwargs)`` runs one of the planning functions
        #: (plan_motion, plan_path, plan_timed_path) and returns its trajectory or raises its
        #: error; default: a direct call. :class:`.planner_pool.PlannerPool` runs them in a
        #: worker process instead, so that planning does not compete for this one's GIL.
        self.planner: Callable[..., Trajectory] = planner or _call
        self.geometry = geometry
        self.limits = limits
        self.dt = 1.0 / rate
        self.pose = geometry.home_pose()
        self.angles: tuple[float, ...] = tuple(float(v) for v in inverse(geometry, self.pose))
        self.velocity: tuple[float, ...] = (0.0,) * 6
        #: the dynamics (payload) and torque rules of every plan and of the held effort; None:
        #: no efforts and no torque check (:meth:`set_torque_check` changes it)
        self.torque = torque
        self.effort: tuple[float, ...] = self._static_effort(self.pose, self.angles)
        self.traj: Trajectory | None = None
        self.stopping = False  #: traj is the stop of a canceled goal (cancel())
        self.t0 = 0.0  # start time of traj (the caller's clock)
        self.goal_id = ""
        self.goal_stamp: Any = None
        self.goal_counter = 0
        self.counts = {
            "accepted": 0, "rejected": 0, "reached": 0, "preempted": 0, "canceled": 0, "halted": 0
        }  # fmt: skip
        self.last_reject = "none"
        self.first_setpoint_latency: list[float] = []  #: s, goal receipt -> first setpoint
        self._received: float | None = None
        self._canceled_now: GoalEvent | None = None
        self._changes = 0  #: counts every change of the motion or hold other than a tick's
        self.lock = threading.Lock()

    # ------------------------------------------------------------------ ticking
    def tick(self, now: float) -> Setpoint:
        """The setpoint at ``now``, or the held one.

        Between two trajectory samples the drive angles are the cubic Hermite interpolant of the
        two samples' angles and rates, the rates are interpolated linearly, so the setpoint is the
        motion at ``now`` exactly and not the sample nearest in time: a tick late by up to half a
        sample would otherwise carry a position error of up to ``rate·dt/2`` (1 mrad at 1 rad/s
        and 2 ms). ``pose`` is the nearest sample's. The last sample is reached from the time it
        is due."""
        reached: GoalEvent | None = None
        with self.lock:
            if self.traj is not None:
                traj = self.traj
                n = len(traj.times)
                x = (now - self.t0) / traj.dt
                # A tick on the sample grid (to float noise) takes the sample itself.
                k = min(max(int(math.floor(x + 1e-6)), 0), n - 1)
                s = x - k
                # (row.tolist(): the same Python floats as float() of each element, cheaper)
                eff = traj.efforts
                if k == n - 1 or s <= 1e-6:
                    self.angles = tuple(traj.angles[k].tolist())
                    self.velocity = tuple(traj.velocities[k].tolist())
                    if eff is not None:
                        self.effort = tuple(eff[k].tolist())
                    near = k
                else:
                    self.angles, self.velocity = _hermite(
                        traj.angles[k], traj.velocities[k],
                        traj.angles[k + 1], traj.velocities[k + 1], s, traj.dt,
                    )  # fmt: skip
                    if eff is not None:  # linear between the samples
                        self.effort = tuple([
                            a + s * (b - a)
                            for a, b in zip(eff[k].tolist(), eff[k + 1].tolist(), strict=True)
                        ])  # fmt: skip
                    near = k + 1 if s >= 0.5 and k + 1 < n - 1 else k
                self.pose = Pose._trusted(
                    tuple(traj.positions[near].tolist()),
                    tuple(traj.quaternions[near].tolist()),
                )
                if k == n - 1:
                    self.velocity = (0.0,) * 6
                    if self.stopping:
                        reached = GoalEvent(
                            self.goal_id, self.goal_stamp, GoalStatusCode.PREEMPTED,
                            "canceled: stopped",
                        )  # fmt: skip
                    else:
                        reached = GoalEvent(
                            self.goal_id, self.goal_stamp, GoalStatusCode.SUCCEEDED, "reached"
                        )
                        self.counts["reached"] += 1
                    self.traj = None
                    self.stopping = False
            if self._received is not None:
                self.first_setpoint_latency.append(now - self._received)
                self._received = None
            return Setpoint(
                self.angles, self.velocity, self.pose, (reached,) if reached else (), self.effort
            )

    def hold_at(self, angles: Sequence[float], pose: Pose) -> bool:
        """Hold ``angles`` (with their ``pose``) from now on, if no motion is active: e.g. the
        measured drives at start-up, so a controller can enable wherever they are. Returns
        whether it took effect (False while a goal is being followed)."""
        q = tuple(float(v) for v in angles)
        if len(q) != 6 or not all(math.isfinite(v) for v in q):
            raise ValueError(f"hold_at: need six finite drive angles, got {angles!r}")
        effort = self._static_effort(pose, q)
        with self.lock:
            if self.traj is not None:
                return False
            self.angles, self.pose, self.velocity = q, pose, (0.0,) * 6
            self.effort = effort
            self._changes += 1
            return True

    @property
    def moving(self) -> bool:
        return self.traj is not None

    def set_torque_check(self, torque: TorqueCheck | None) -> None:
        """Plan every goal from now on with ``torque`` (e.g. a new payload), and hold with its
        gravity torque. A motion being followed keeps the efforts it was planned with."""
        with self.lock:
            self.torque = torque
            if self.traj is None:
                self.effort = self._static_effort(self.pose, self.angles)

    def _static_effort(self, pose: Pose, angles: Sequence[float]) -> tuple[float, ...]:
        """The torques that hold ``pose`` still (empty without dynamics; NaN where none does)."""
        if self.torque is None:
            return ()
        try:
            return tuple(gravity_torques(self.torque.model, pose, angles=angles))
        except (KinematicsError, ValueError):
            return (math.nan,) * 6

    # ------------------------------------------------------------------ goals
    def pose_goal(
        self,
        now: float,
        position: tuple[float, float, float],
        orientation: tuple[float, float, float, float],
        *,
        frame_id: str = "",
        stamp: Any = None,
        velocity_scaling: float = 1.0,
        min_duration: float = 0.0,
        kind: str = "pose",
    ) -> list[GoalEvent]:
        """A pose goal received at ``now``: its events (ACTIVE [+ PREEMPTED], or REJECTED).

        ``velocity_scaling`` in (0, 1] slows the motion down (the limits scaled in time,
        :meth:`MotionLimits.scaled`); ``min_duration`` (s) stretches it to take at least that
        long (exactly that long from rest). ``kind`` prefixes the goal id."""

        def plan(t: float) -> Trajectory:
            check_frame(frame_id)
            goal = Pose(position, orientation)  # ValueError names what is wrong
            scale, duration = float(velocity_scaling), float(min_duration)
            if not 0.0 < scale <= 1.0:
                raise ValueError(f"velocity_scaling {velocity_scaling!r} must be in (0, 1]")
            if not 0.0 <= duration <= MAX_GOAL_DURATION:
                raise ValueError(
                    f"duration {min_duration!r} s must be in [0, {MAX_GOAL_DURATION:g}] s"
                )
            start, angles, twist = self._start_state(t)
            self._check_reachable(goal, angles, "goal")

            return self.planner(
                plan_pose_goal, self.geometry, self.limits, self.dt, goal, start, angles, twist,
                scale, duration, self.torque,
            )  # fmt: skip

        return self._handle(kind, now, stamp, plan)

    def path_goal(
        self,
        now: float,
        waypoints: Sequence[Waypoint] | Callable[[], Sequence[Waypoint]],
        *,
        frame_id: str = "",
        path_stamp: float = 0.0,
        stamp: Any = None,
    ) -> list[GoalEvent]:
        """A path goal received at ``now`` (``path_stamp``: its header stamp in s, 0 = unset).
        ``waypoints`` may be a (picklable) function that returns them, called where the goal is
        planned (the worker process with PlannerPool)."""
        return self._waypoint_goal("path", now, waypoints, frame_id, path_stamp, stamp)

    def trajectory_goal(
        self,
        now: float,
        waypoints: Sequence[Waypoint] | Callable[[], Sequence[Waypoint]],
        *,
        frame_id: str = "",
        path_stamp: float = 0.0,
        stamp: Any = None,
    ) -> list[GoalEvent]:
        """A timed path (every pose with its time, same time rules as :meth:`path_goal`),
        followed smoothly through every pose (:func:`.timed_path.plan_timed_path`)."""
        return self._waypoint_goal("trajectory", now, waypoints, frame_id, path_stamp, stamp)

    def _waypoint_goal(
        self,
        kind: str,
        now: float,
        waypoints: Sequence[Waypoint] | Callable[[], Sequence[Waypoint]],
        frame_id: str,
        path_stamp: float,
        stamp: Any,
    ) -> list[GoalEvent]:
        def plan(t: float) -> Trajectory:
            start, angles, twist = self._start_state(t)
            # Checking and planning in one call of the planner: with PlannerPool all of it (the
            # decoding too, when ``waypoints`` is a function) runs in the worker process.
            return self.planner(
                plan_waypoints, kind, self.geometry, self.limits, self.dt, waypoints, frame_id,
                path_stamp, start, angles, twist, self.torque,
            )  # fmt: skip

        return self._handle(kind, now, stamp, plan)

    def reject(self, kind: str, stamp: Any, reason: str) -> list[GoalEvent]:
        """A goal of ``kind`` refused before planning (e.g. a full queue): its REJECTED event,
        with an id from the same counter as every other goal."""
        goal_id = self._next_id(kind)
        with self.lock:
            self.counts["rejected"] += 1
            self.last_reject = reason
        return [GoalEvent(goal_id, stamp, GoalStatusCode.REJECTED, reason)]

    def _plan_in_time(
        self,
        plan: Callable[[float], Trajectory],
        now: float,
        install: Callable[[Trajectory, float], _T],
    ) -> _T:
        """``plan(t)`` from the stream's state at ``t`` (first ``now``), then
        ``install(trajectory, start time)`` under the lock, in the same hold of it as the check
        that the plan still fits (see the module docstring). Raises if every one of
        :data:`PLAN_ATTEMPTS` plans would have been entered more than :data:`MAX_ENTRY_JUMP`
        from the stream's setpoint."""
        clock = self.clock
        t = now
        gap = 0.0
        for _ in range(PLAN_ATTEMPTS):
            with self.lock:
                before = (self.traj, self.angles, self._changes)
            traj = plan(t)
            with self.lock:
                if clock is None:
                    return install(traj, t)
                at = clock()
                if (self.traj, self.angles, self._changes) == before and before[0] is None:
                    return install(traj, max(t, at))  # planned from rest, still there: now
                # entered where it began (t): the point it would be at now, against the
                # setpoint the stream has got to
                k = min(len(traj.times) - 1, max(0, int(round((at - t) / traj.dt))))
                here = traj.angles[k].tolist()
                gap = max(abs(a - b) for a, b in zip(here, self.angles, strict=True))
                if gap <= MAX_ENTRY_JUMP:
                    return install(traj, t)
            t = at  # the stream moved on too far meanwhile: plan again from where it is now
        raise ValueError(
            f"not started: planned {PLAN_ATTEMPTS} times, and each plan took so long that the "
            f"motion had moved on ({gap:.3f} rad from where the plan would be now, limit "
            f"{MAX_ENTRY_JUMP:g}); the machine is too busy. The current motion continues"
        )

    def _next_id(self, kind: str) -> str:
        with self.lock:  # goals may come from two threads (the node's callbacks and planner)
            self.goal_counter += 1
            return f"{kind}-{self.goal_counter}"

    def _handle(
        self, kind: str, now: float, stamp: Any, plan: Callable[[float], Trajectory]
    ) -> list[GoalEvent]:
        goal_id = self._next_id(kind)
        events: list[GoalEvent] = []

        def install(traj: Trajectory, t0: float) -> Trajectory:  # under self.lock
            self._received = now  # the next tick measures goal -> first setpoint
            if self.traj is not None:
                self.counts["preempted"] += 1
                events.append(
                    GoalEvent(
                        self.goal_id,
                        self.goal_stamp,
                        GoalStatusCode.PREEMPTED,
                        f"preempted by {goal_id}",
                    )
                )
            self.traj = traj
            self.stopping = False
            self.t0 = t0
            self.goal_id, self.goal_stamp = goal_id, stamp
            self.counts["accepted"] += 1
            self._changes += 1
            return traj

        try:
            traj = self._plan_in_time(plan, now, install)
        except Exception as exc:  # noqa: BLE001 - any bad goal is rejected, never raised
            reason = str(exc) or type(exc).__name__
            with self.lock:  # goals come from two threads of the node (reject and planning)
                self.counts["rejected"] += 1
                self.last_reject = reason
            return [GoalEvent(goal_id, stamp, GoalStatusCode.REJECTED, reason)]
        target = Pose._trusted(
            tuple(traj.positions[-1].tolist()), tuple(traj.quaternions[-1].tolist())
        )
        events.append(
            GoalEvent(
                goal_id,
                stamp,
                GoalStatusCode.ACTIVE,
                f"accepted: {traj.duration:.3f} s, {len(traj.times)} samples"
                + (f"; {traj.note}" if traj.note else ""),
                target,
            )
        )
        return events

    @property
    def active_goal(self) -> str:
        """The id of the goal being followed ('' when idle; a canceled one while it stops)."""
        with self.lock:
            return self.goal_id if self.traj is not None else ""

    def time_left(self, now: float) -> tuple[float, float]:
        """``(progress 0..1, seconds left)`` of the motion being followed ((1, 0) when idle)."""
        with self.lock:
            traj = self.traj
            if traj is None or traj.duration <= 0.0:
                return 1.0, 0.0
            elapsed = min(max(now - self.t0, 0.0), traj.duration)
            return elapsed / traj.duration, traj.duration - elapsed

    def cancel(self, now: float, goal_id: str) -> bool:
        """Stop goal ``goal_id`` smoothly where it is: a motion from the setpoint about to be
        sent, with its velocity, to the pose it would reach braking at the platform limits (or
        back to that setpoint, if the braking pose is out of reach); it ends with a PREEMPTED
        event, text "canceled: stopped". False (nothing changes) if that goal is not the one
        being followed or is already stopping."""
        with self.lock:
            if self.traj is None or self.goal_id != goal_id or self.stopping:
                return False

        def plan(t: float) -> Trajectory:
            start, angles, twist = self._start_state(t)
            if twist is not None and any(abs(v) > 0.0 for part in twist for v in part):
                for goal in (braking_pose(start, twist, self.limits), start):
                    try:
                        return self.planner(
                            plan_stop, self.torque, self.geometry, start, goal, self.limits,
                            dt=self.dt, start_angles=angles, start_twist=twist,
                        )  # fmt: skip
                    except (ValueError, KinematicsError):
                        continue
            raise _NoStop

        def install(stop: Trajectory, t0: float) -> bool:  # under self.lock
            if self.traj is None or self.goal_id != goal_id or self.stopping:
                return False  # it ended, or another cancel stopped it, meanwhile
            self.counts["canceled"] += 1
            self.traj, self.t0, self.stopping = stop, t0, True
            self._changes += 1
            return True

        try:
            return self._plan_in_time(plan, now, install)
        except (_NoStop, ValueError):  # at rest, no smooth stop found, or no plan in time
            pass
        with self.lock:  # hold the setpoint about to be sent (on a clock that went on)
            if self.traj is None or self.goal_id != goal_id or self.stopping:
                return False
            self.counts["canceled"] += 1
            start, angles, _ = self._state_at(self.clock() if self.clock else now)
            self.traj = None
            self.pose, self.angles, self.velocity = start, angles, (0.0,) * 6
            self.effort = self._static_effort(start, angles)
            self._changes += 1
            self._canceled_now = GoalEvent(
                goal_id, self.goal_stamp, GoalStatusCode.PREEMPTED, "canceled: stopped"
            )
            return True

    def take_canceled(self) -> list[GoalEvent]:
        """The event of a goal :meth:`cancel` stopped at once (it was at rest), if any."""
        with self.lock:
            ev, self._canceled_now = self._canceled_now, None
        return [ev] if ev is not None else []

    def halt(self, goal_id: str | None = None) -> bool:
        """End the motion at once, holding the current setpoint (when nothing follows it any
        more: the controller left ENABLED, the feedback stopped). ``goal_id``: only that goal.
        Returns whether a motion was ended; it ends without an event."""
        with self.lock:
            if self.traj is None or (goal_id is not None and self.goal_id != goal_id):
                return False
            self.traj, self.stopping = None, False
            self.velocity = (0.0,) * 6
            self.effort = self._static_effort(self.pose, self.angles)
            self.counts["halted"] += 1
            self._changes += 1
            return True

    def _check_reachable(self, pose: Pose, angles: tuple[float, ...], what: str) -> None:
        check_reachable(self.geometry, pose, angles, what)

    def _start_state(self, now: float) -> tuple[Pose, tuple[float, ...], Any]:
        """Where a new motion starts: the setpoint the stream sends next, with its twist."""
        with self.lock:
            return self._state_at(now)

    def _state_at(self, now: float) -> tuple[Pose, tuple[float, ...], Any]:
        """:meth:`_start_state` with the lock held."""
        traj = self.traj
        if traj is None:
            return self.pose, self.angles, None
        k = min(len(traj.times) - 1, max(0, int(round((now - self.t0) / traj.dt)) + 1))
        pose, twist = traj.state_at(float(traj.times[k]))
        return pose, tuple(float(v) for v in traj.angles[k]), twist


class _NoStop(Exception):
    """cancel(): the stream is at rest, or no smooth stop was found."""


def _call(function: Callable[..., Trajectory], *args: Any, **kwargs: Any) -> Trajectory:
    return function(*args, **kwargs)


def _hermite(
    q0: Any, v0: Any, q1: Any, v1: Any, s: float, dt: float
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Cubic Hermite interpolation at ``s`` in [0, 1] between two samples ``dt`` apart:
    (angles, rates), the rates interpolated linearly."""
    s2 = s * s
    s3 = s2 * s
    h00, h01 = 2 * s3 - 3 * s2 + 1, 3 * s2 - 2 * s3
    h10, h11 = (s3 - 2 * s2 + s) * dt, (s3 - s2) * dt
    v0l, v1l = v0.tolist(), v1.tolist()
    angles = tuple(
        [
            float(h00 * a + h10 * b + h01 * c + h11 * d)
            for a, b, c, d in zip(q0.tolist(), v0l, q1.tolist(), v1l, strict=True)
        ]
    )
    rates = tuple([float(b + s * (d - b)) for b, d in zip(v0l, v1l, strict=True)])
    return angles, rates
