"""ik_service's actions ``/hexa/move_to_pose`` (MoveToPose) and ``/hexa/follow_path`` (FollowPath).

A goal is planned on ik_service's goal thread like a topic goal; its execute callback then
awaits the goal's :class:`~hexa_kinematics.goal_outcome.Outcome` and returns it as the result.
The servers live on a node of their own (``ik_service_actions``) spun by a
SingleThreadedExecutor on a thread of its own: rclpy 7.1.5's EventsExecutor, which ik_service's
node uses for its 500 Hz drive states, spins without sleeping while a task awaits a Future and
took the GIL from the control cycle (docs/performance.md, "Action goals").
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any, Protocol

import rclpy
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.executors import SingleThreadedExecutor
from rclpy.task import Future

from hexa_msgs_py.action import FollowPath, MoveToPose
from hexa_runtime.ros_main import start_side_executor

from .goal_outcome import GoalOutcomes, Outcome, OutcomeCode
from .goal_stream import GoalStream, Waypoint
from .ros_messages import pose_to_msg

__all__ = ["GoalActions"]

Plan = Callable[[float], list[Any]]


class ActionHost(Protocol):
    """What the actions need of ik_service (its node implements it)."""

    @property
    def context(self) -> Any: ...
    @property
    def stream(self) -> GoalStream: ...
    @property
    def outcomes(self) -> GoalOutcomes | None: ...
    @property
    def lock(self) -> Any: ...  # guards fk_pose and fk_angles
    @property
    def fk_pose(self) -> Any: ...
    @property
    def fk_angles(self) -> list[float] | None: ...
    @property
    def max_path_poses(self) -> int: ...

    def submit(
        self, kind: str, stamp: Any, job: Plan, taken: Callable[[list[Any]], None] | None = None
    ) -> None: ...

    def cancel_goal(self, goal_id: str) -> None: ...


class GoalActions:
    """The two action servers of ik_service, their goals' results and 10 Hz feedback."""

    def __init__(self, host: ActionHost) -> None:
        self.host = host
        #: action goals being executed: stream goal id -> (goal handle, future of its Outcome)
        self._goals: dict[str, tuple[Any, Future, Any]] = {}
        self._ids: dict[bytes, str] = {}  #: action goal uuid -> stream goal id
        self._lock = threading.Lock()
        self.node = rclpy.create_node("ik_service_actions", context=host.context)
        self.executor = SingleThreadedExecutor(context=host.context)
        self.executor.add_node(self.node)
        self.servers = [
            ActionServer(
                self.node,
                action_type,
                name,
                execute_callback=execute,
                goal_callback=lambda _request: GoalResponse.ACCEPT,
                cancel_callback=self._on_cancel,
            )  # fmt: skip
            for action_type, name, execute in (
                (MoveToPose, "/hexa/move_to_pose", self._execute_move),
                (FollowPath, "/hexa/follow_path", self._execute_path),
            )
        ]
        self.node.create_timer(0.1, self._feedback)
        self._stop = threading.Event()
        self._thread = start_side_executor(self.executor, self._stop, host.context, "ik_actions")

    def complete(self, goal_id: str, outcome: Outcome) -> None:
        """The stream goal ``goal_id`` ended: its action (if it is one) returns ``outcome``."""
        with self._lock:
            entry = self._goals.pop(goal_id, None)
        if entry is not None and not entry[1].done():
            entry[1].set_result(outcome)
            self.executor.wake()  # it does not wake for a Future set on another thread

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.executor.shutdown()
        for server in self.servers:
            server.destroy()
        self.node.destroy_node()

    async def _execute_move(self, handle: Any) -> Any:
        g = handle.request
        p, o = g.target.pose.position, g.target.pose.orientation
        position, orientation = (p.x, p.y, p.z), (o.x, o.y, o.z, o.w)
        frame_id, stamp = g.target.header.frame_id, g.target.header.stamp
        scale = g.velocity_scaling if g.velocity_scaling != 0.0 else 1.0
        stream = self.host.stream

        def plan(now: float) -> list[Any]:
            return stream.pose_goal(
                now, position, orientation, frame_id=frame_id, stamp=stamp,
                velocity_scaling=scale, min_duration=g.duration, kind="move",
            )  # fmt: skip

        return await self._run(handle, MoveToPose, "move", stamp, plan)

    async def _execute_path(self, handle: Any) -> Any:
        g = handle.request
        path = g.path
        kind = "trajectory" if g.timed else "path"
        hs = path.header.stamp
        n, most = len(path.poses), self.host.max_path_poses
        stream = self.host.stream
        if n > most:
            reason = (
                f"the {kind} has {n} poses; at most {most} are allowed (parameter max_path_poses)"
            )

            def plan(now: float) -> list[Any]:
                return stream.reject(kind, hs, reason)
        else:
            waypoints = [
                Waypoint(
                    (ps.pose.position.x, ps.pose.position.y, ps.pose.position.z),
                    (
                        ps.pose.orientation.x,
                        ps.pose.orientation.y,
                        ps.pose.orientation.z,
                        ps.pose.orientation.w,
                    ),
                    ps.header.stamp.sec + ps.header.stamp.nanosec * 1e-9,
                    ps.header.frame_id,
                )  # fmt: skip
                for ps in path.poses
            ]
            follow = stream.trajectory_goal if g.timed else stream.path_goal

            def plan(now: float) -> list[Any]:
                return follow(
                    now, waypoints, frame_id=path.header.frame_id,
                    path_stamp=hs.sec + hs.nanosec * 1e-9, stamp=hs,
                )  # fmt: skip

        return await self._run(handle, FollowPath, kind, hs, plan)

    async def _run(self, handle: Any, action: Any, kind: str, stamp: Any, plan: Plan) -> Any:
        """Plan on the goal thread, then wait (without blocking the executor) for the goal's
        outcome; the result says how it ended and what was measured."""
        done: Future = Future()
        stream = self.host.stream

        def job(now: float) -> list[Any]:
            if handle.is_cancel_requested:
                return stream.reject(kind, stamp, "canceled before it started")
            return plan(now)

        def taken(events: list[Any]) -> None:
            if events:  # the goal's own event is the last (a PREEMPTED one may come first)
                with self._lock:
                    self._goals[events[-1].goal_id] = (handle, done, action)
                    self._ids[bytes(handle.goal_id.uuid)] = events[-1].goal_id

        self.host.submit(kind, stamp, job, taken)
        outcome: Outcome = await done
        with self._lock:
            self._ids.pop(bytes(handle.goal_id.uuid), None)
        code = outcome.code
        if handle.is_cancel_requested and code == OutcomeCode.REJECTED:
            code = OutcomeCode.CANCELED  # canceled before it started
        result = action.Result(
            code=int(code), message=outcome.text,
            position_error=float(outcome.position_error), angle_error=float(outcome.angle_error),
        )  # fmt: skip
        if outcome.pose is not None:
            result.final_pose = pose_to_msg(outcome.pose)
        if code == OutcomeCode.REACHED:
            handle.succeed()
        elif code == OutcomeCode.CANCELED and handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
        return result

    def _on_cancel(self, handle: Any) -> CancelResponse:
        """Cancel: the goal stops smoothly where it is (planned on the goal thread)."""
        with self._lock:
            goal_id = self._ids.get(bytes(handle.goal_id.uuid), "")
        if goal_id:  # (not yet planned: its job sees the request and does not start it)
            self.host.cancel_goal(goal_id)
        return CancelResponse.ACCEPT

    def _feedback(self) -> None:
        """10 Hz: feedback of the action goal being followed."""
        host = self.host
        stream, outcomes = host.stream, host.outcomes
        goal_id = outcomes.goal_id if outcomes is not None else stream.active_goal
        with self._lock:
            entry = self._goals.get(goal_id) if goal_id else None
        if entry is None:
            return
        handle, _done, action = entry
        if stream.active_goal == goal_id:
            progress, left = stream.time_left(time.monotonic())
        else:
            progress, left = 1.0, 0.0  # settling
        fb = action.Feedback(progress=progress, time_left=left)
        with host.lock:
            measured, q, sp = host.fk_pose, host.fk_angles, stream.angles
        if measured is not None:
            fb.measured_pose = pose_to_msg(measured)
        dp, da = outcomes.errors() if outcomes is not None else (-1.0, -1.0)
        fb.position_error, fb.angle_error = float(dp), float(da)
        fb.max_following_error = (
            max(abs(a - b) for a, b in zip(sp, q, strict=True)) if q is not None else -1.0
        )
        handle.publish_feedback(fb)
