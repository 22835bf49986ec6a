"""How a goal really ended: from the measured pose, not from the setpoint stream (ROS-free).

:class:`~hexa_kinematics.goal_stream.GoalStream` knows when the last setpoint of a goal was sent;
whether the mechanism got there is a question for the drives. :class:`GoalOutcomes` follows the
goal being executed and decides its end from what it is told:

- the stream's events (:meth:`GoalOutcomes.stream_event`): ACTIVE starts following a goal and
  its target; SUCCEEDED (setpoints done) starts the settling; PREEMPTED ends it as preempted or,
  after :meth:`GoalStream.cancel`, as canceled; REJECTED ends it as rejected;
- measured platform poses (:meth:`GoalOutcomes.measured`, the FK of the drive states);
- the controller's state (:meth:`GoalOutcomes.controller`), once one has been heard;
- the time (:meth:`GoalOutcomes.check`), for the settle and feedback timeouts.

A goal is REACHED only when a measured pose within the tolerance (position and angle) arrives
after its setpoints have ended, within ``settle_timeout``. It ends CONTROLLER when the controller
is heard in any state but ENABLED while the goal runs, FEEDBACK_LOST when no measured pose
arrived for ``feedback_timeout`` while it runs, NOT_REACHED when the settling time ran out.
Every end is an :class:`Outcome` with a sentence that says why, the last measured pose and the
errors to the target. Thread-safe. Times are seconds on one monotonic clock.
"""

from __future__ import annotations

import enum
import math
import threading
from dataclasses import dataclass
from typing import Any

from .errors import KinematicsError
from .forward import forward
from .goal_stream import GoalEvent, GoalStatusCode
from .pose import Pose

__all__ = ["ArrivalConfig", "GoalOutcomes", "MeasuredGoals", "Outcome", "OutcomeCode"]


class OutcomeCode(enum.IntEnum):
    """How a goal ended (the codes of the MoveToPose / FollowPath results)."""

    REACHED = 0
    REJECTED = 1
    CANCELED = 2
    PREEMPTED = 3
    CONTROLLER = 4
    FEEDBACK_LOST = 5
    NOT_REACHED = 6

    @property
    def status(self) -> GoalStatusCode:
        """The actionlib_msgs/GoalStatus code published on /hexa/goal_status."""
        return _STATUS[self]


_STATUS = {
    OutcomeCode.REACHED: GoalStatusCode.SUCCEEDED,
    OutcomeCode.REJECTED: GoalStatusCode.REJECTED,
    OutcomeCode.CANCELED: GoalStatusCode.PREEMPTED,  # actionlib: canceled after it started
    OutcomeCode.PREEMPTED: GoalStatusCode.PREEMPTED,
    OutcomeCode.CONTROLLER: GoalStatusCode.ABORTED,
    OutcomeCode.FEEDBACK_LOST: GoalStatusCode.ABORTED,
    OutcomeCode.NOT_REACHED: GoalStatusCode.ABORTED,
}


@dataclass(frozen=True)
class ArrivalConfig:
    """When a goal counts as reached (defaults: the ik_service parameters')."""

    position_tolerance: float = 2e-4  #: m
    angle_tolerance: float = math.radians(0.02)  #: rad
    settle_timeout: float = 2.0  #: s after the last setpoint to get within the tolerance
    feedback_timeout: float = 0.25  #: s without a measured pose while a goal runs

    def __post_init__(self) -> None:
        for name in ("position_tolerance", "angle_tolerance", "settle_timeout", "feedback_timeout"):
            v = getattr(self, name)
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float))
                or not (math.isfinite(v) and v > 0.0)
            ):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")


@dataclass(frozen=True)
class Outcome:
    goal_id: str
    stamp: Any  #: the goal's header stamp, as in its GoalEvents
    code: OutcomeCode
    text: str
    pose: Pose | None  #: the last measured pose (None: none was measured)
    position_error: float  #: m to the target (-1: not measured, or no target)
    angle_error: float  #: rad to the target (-1: not measured, or no target)

    @property
    def status(self) -> GoalStatusCode:
        return self.code.status


class GoalOutcomes:
    """Follows the goal being executed and decides how it ends (see the module docstring)."""

    def __init__(self, config: ArrivalConfig | None = None) -> None:
        self.config = config or ArrivalConfig()
        self.lock = threading.Lock()
        self.goal_id = ""  #: the goal followed ('' when none)
        self._stamp: Any = None
        self._target: Pose | None = None
        self._settle_from: float | None = None  #: when its setpoints ended
        self._canceling = False
        self.pose: Pose | None = None  #: the last measured pose
        self._pose_at: float | None = None
        self._watch_from = 0.0  #: feedback is expected from here on
        self.controller_state = ""  #: the last state heard ('' = none heard)
        self.controller_reason = ""
        self.counts = {c.name.lower(): 0 for c in OutcomeCode}
        #: a goal whose setpoints ended before its ACTIVE event came here (another thread's
        #: tick can end a one-sample motion first): (goal id, when)
        self._ended_early: tuple[str, float] = ("", 0.0)

    # ------------------------------------------------------------------ inputs
    def measured(self, pose: Pose, now: float) -> list[Outcome]:
        """A measured platform pose at ``now``; the goal's end if this pose reaches it."""
        with self.lock:
            self.pose, self._pose_at = pose, now
            if not self.goal_id or self._settle_from is None or self._canceling:
                return []
            dp, da = self._errors()
            c = self.config
            if dp <= c.position_tolerance and da <= c.angle_tolerance:
                return [
                    self._end(
                        OutcomeCode.REACHED,
                        f"reached: measured {dp * 1e3:.4f} mm, {math.degrees(da):.4f} deg from "
                        f"the target {_settle_text(now - self._settle_from)}",
                    )
                ]
            return []

    def controller(self, text: str, now: float) -> list[Outcome]:
        """The controller's state, as ``"STATE: reason"`` (/hexa/controller/state)."""
        state, _, reason = text.partition(":")
        with self.lock:
            self.controller_state, self.controller_reason = state.strip(), reason.strip()
            if not self.goal_id or self.controller_state == "ENABLED":
                return []
            return [self._end(OutcomeCode.CONTROLLER, f"the controller is {self._controller()}")]

    def refusal(self) -> str:
        """Why a new goal cannot be executed now ('' if it can): the controller, once heard,
        must be ENABLED."""
        with self.lock:
            if self.controller_state and self.controller_state != "ENABLED":
                return (
                    f"the controller is {self._controller()}: nothing would follow the motion; "
                    "enable it first (/hexa/controller/enable)"
                )
            return ""

    def stream_event(self, ev: GoalEvent, now: float) -> list[Outcome]:
        """An event of the GoalStream; the ends it brings (of this goal or the one before)."""
        out: list[Outcome] = []
        with self.lock:
            if ev.status == GoalStatusCode.REJECTED:
                self.counts["rejected"] += 1
                return [Outcome(ev.goal_id, ev.stamp, OutcomeCode.REJECTED, ev.text, self.pose,
                                -1.0, -1.0)]  # fmt: skip
            if ev.status == GoalStatusCode.ACTIVE:
                if self.goal_id and self.goal_id != ev.goal_id:  # (its PREEMPTED came first)
                    out.append(self._end(OutcomeCode.PREEMPTED, f"preempted by {ev.goal_id}"))
                self.goal_id, self._stamp, self._target = ev.goal_id, ev.stamp, ev.target
                self._settle_from, self._canceling = None, False
                self._watch_from = now
                early_id, early_at = self._ended_early
                if early_id == ev.goal_id:
                    self._settle_from = early_at
                return out
            if ev.goal_id != self.goal_id:
                if ev.status == GoalStatusCode.SUCCEEDED:
                    self._ended_early = (ev.goal_id, now)
                return out
            if ev.status == GoalStatusCode.SUCCEEDED:
                # the next measured pose decides (one measured before may be of the way there)
                self._settle_from = now
            elif ev.status == GoalStatusCode.PREEMPTED:
                if self._canceling or ev.text.startswith("canceled"):
                    out.append(self._end(OutcomeCode.CANCELED, self._canceled_text()))
                else:
                    out.append(self._end(OutcomeCode.PREEMPTED, ev.text))
        return out

    def canceling(self, goal_id: str) -> None:
        """Goal ``goal_id`` is being stopped (GoalStream.cancel): its PREEMPTED ends it as
        canceled, and no pose ends it as reached meanwhile."""
        with self.lock:
            if goal_id == self.goal_id:
                self._canceling = True

    def end(self, goal_id: str, code: OutcomeCode, text: str) -> list[Outcome]:
        """End goal ``goal_id`` from outside (e.g. the node halted it); [] if not followed."""
        with self.lock:
            if goal_id != self.goal_id or not goal_id:
                return []
            return [self._end(code, text)]

    def check(self, now: float) -> list[Outcome]:
        """Timeouts at ``now``: the feedback while a goal runs, the settling after it."""
        if not self.goal_id:  # (read without the lock: the common case costs nothing)
            return []
        with self.lock:
            if not self.goal_id:
                return []
            c = self.config
            last = self._pose_at if self._pose_at is not None else -math.inf
            since = max(last, self._watch_from)
            if now - since > c.feedback_timeout:
                heard = (
                    "no drive state has arrived since the goal started"
                    if last < self._watch_from
                    else f"no drive state for {now - last:.3f} s"
                )
                return [
                    self._end(
                        OutcomeCode.FEEDBACK_LOST,
                        f"feedback lost: {heard} (goal_feedback_timeout {c.feedback_timeout:g} s)",
                    )
                ]
            if (
                self._settle_from is not None
                and not self._canceling
                and now - self._settle_from > c.settle_timeout
            ):
                dp, da = self._errors()
                return [
                    self._end(
                        OutcomeCode.NOT_REACHED,
                        f"not reached: {c.settle_timeout:g} s after the last setpoint the "
                        f"measured pose is {dp * 1e3:.4f} mm, {math.degrees(da):.4f} deg from the "
                        f"target (tolerance {c.position_tolerance * 1e3:g} mm, "
                        f"{math.degrees(c.angle_tolerance):g} deg)",
                    )
                ]
            return []

    # ------------------------------------------------------------------ state for feedback
    def errors(self) -> tuple[float, float]:
        """(m, rad) from the last measured pose to the goal's target ((-1, -1): unknown)."""
        with self.lock:
            return self._errors()

    # ------------------------------------------------------------------ internals (locked)
    def _errors(self) -> tuple[float, float]:
        if self.pose is None or self._target is None:
            return -1.0, -1.0
        return self.pose.distance(self._target)

    def _controller(self) -> str:
        why = f" ({self.controller_reason})" if self.controller_reason else ""
        return f"{self.controller_state}{why}"

    def _canceled_text(self) -> str:
        if self.pose is None:
            return "canceled: stopped (no pose measured)"
        p = self.pose.position
        return f"canceled: stopped at ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m"

    def _end(self, code: OutcomeCode, text: str) -> Outcome:
        dp, da = self._errors()
        out = Outcome(self.goal_id, self._stamp, code, text, self.pose, dp, da)
        self.counts[code.name.lower()] += 1
        self.goal_id, self._stamp, self._target = "", None, None
        self._settle_from, self._canceling = None, False
        return out


def _settle_text(seconds: float) -> str:
    return f"{seconds:.3f} s after the last setpoint"


class MeasuredGoals:
    """A GoalStream's events as ik_service publishes them with ``confirm_arrival``: ACTIVE as
    it comes, every end as :class:`GoalOutcomes` decides it, from drive states (their FK,
    warm-started from the last) and the controller's state. A goal that nothing follows any
    more (CONTROLLER, FEEDBACK_LOST) stops the stream (:meth:`GoalStream.halt`). The lockstep
    rig and ``regress`` run this, so the golden bags' statuses follow the same rules as the
    node's."""

    def __init__(self, stream: Any, geometry: Any, config: ArrivalConfig | None = None) -> None:
        self.stream = stream
        self.geometry = geometry
        self.outcomes = GoalOutcomes(config)
        self.fk_pose: Pose | None = None

    def events(self, events: Any, now: float) -> list[GoalEvent]:
        out: list[GoalEvent] = []
        for ev in events:
            if ev.status == GoalStatusCode.ACTIVE:
                out.append(ev)
            out += self._ended(self.outcomes.stream_event(ev, now))
        return out

    def drive_state(self, positions: Any, now: float) -> list[GoalEvent]:
        try:
            pose = forward(
                self.geometry, list(positions), self.fk_pose or self.geometry.home_pose()
            )
        except (KinematicsError, ValueError):
            return []
        self.fk_pose = pose
        return self._ended(self.outcomes.measured(pose, now))

    def controller(self, text: str, now: float) -> list[GoalEvent]:
        return self._ended(self.outcomes.controller(text, now))

    def check(self, now: float) -> list[GoalEvent]:
        return self._ended(self.outcomes.check(now))

    def refusal(self) -> str:
        return self.outcomes.refusal()

    def _ended(self, outcomes: list[Outcome]) -> list[GoalEvent]:
        for o in outcomes:
            if o.code in (OutcomeCode.CONTROLLER, OutcomeCode.FEEDBACK_LOST):
                self.stream.halt(o.goal_id)
        return [GoalEvent(o.goal_id, o.stamp, o.status, o.text) for o in outcomes]
