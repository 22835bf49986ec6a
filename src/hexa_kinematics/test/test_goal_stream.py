"""GoalStream: the ROS-free goal logic of ik_service, driven with explicit times (no clock)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import hexa_kinematics as hk
from hexa_kinematics.goal_stream import GoalStatusCode, GoalStream, Waypoint
from hexa_kinematics.motion import MotionLimits

RATE = 500.0
DT = 1.0 / RATE
G = hk.Geometry.default()
HOME = G.home_pose()
Z0 = HOME.position[2]
LEVEL = (0.0, 0.0, 0.0, 1.0)


def stream() -> GoalStream:
    return GoalStream(G, MotionLimits(), RATE)


def run(s: GoalStream, t0: float, seconds: float) -> tuple[np.ndarray, list]:
    angles, events = [], []
    for k in range(int(round(seconds * RATE))):
        sp = s.tick(t0 + k * DT)
        angles.append(sp.angles)
        events.extend(sp.events)
    return np.array(angles), events


def test_pose_goal_is_accepted_and_reached_at_the_goal_angles() -> None:
    s = stream()
    goal = ((0.01, -0.005, Z0 + 0.01), hk.quaternion_from_rpy(0.05, 0.0, 0.1))
    events = s.pose_goal(10.0, *goal, frame_id="hexa_base")
    assert [e.status for e in events] == [GoalStatusCode.ACTIVE]
    assert events[0].goal_id == "pose-1" and events[0].text.startswith("accepted: ")
    angles, ended = run(s, 10.0, 3.0)
    assert [(e.goal_id, e.status) for e in ended] == [("pose-1", GoalStatusCode.SUCCEEDED)]
    want = hk.inverse(G, hk.Pose(*goal))
    assert np.abs(angles[-1] - np.asarray(want)).max() < 1e-9
    assert not s.moving and s.velocity == (0.0,) * 6
    assert s.counts == {
        "accepted": 1, "rejected": 0, "reached": 1, "preempted": 0, "canceled": 0, "halted": 0
    }  # fmt: skip
    # The first setpoint came with the first tick after the goal.
    assert s.first_setpoint_latency == [pytest.approx(0.0)]


@pytest.mark.parametrize(
    ("position", "orientation", "frame", "reason"),
    [
        ((0.0, 0.0, Z0 + 0.5), LEVEL, "", "unreachable"),
        ((math.nan, 0.0, Z0), LEVEL, "", "finite"),
        ((0.0, 0.0, Z0), (0.0, 0.0, 0.0, 0.0), "", "quaternion"),
        ((0.0, 0.0, Z0), LEVEL, "world", "frame_id 'world'"),
    ],
)
def test_bad_goals_are_rejected_and_leave_the_stream_unchanged(
    position: tuple, orientation: tuple, frame: str, reason: str
) -> None:
    s = stream()
    before = s.tick(0.0).angles
    events = s.pose_goal(0.0, position, orientation, frame_id=frame)
    assert [e.status for e in events] == [GoalStatusCode.REJECTED]
    assert reason in events[0].text, events[0].text
    assert s.last_reject == events[0].text
    angles, ended = run(s, 0.002, 0.1)
    assert not ended and (angles == np.asarray(before)).all()


def test_preemption_is_continuous_and_reported() -> None:
    s = stream()
    s.pose_goal(0.0, (0.02, 0.0, Z0), LEVEL)
    first, _ = run(s, 0.0, 0.3)
    events = s.pose_goal(0.3, (-0.02, 0.01, Z0), LEVEL)
    assert [(e.goal_id, e.status) for e in events] == [
        ("pose-1", GoalStatusCode.PREEMPTED),
        ("pose-2", GoalStatusCode.ACTIVE),
    ]
    second, ended = run(s, 0.3, 4.0)
    assert [e.goal_id for e in ended] == ["pose-2"]
    steps = np.abs(np.diff(np.vstack([first, second]), axis=0)).max()
    assert steps < 3.0 * DT * 1.5  # never faster than the drive velocity limit (3 rad/s)


def test_path_arrival_times_relative_to_path_stamp_and_in_the_past() -> None:
    s = stream()
    wps = [
        Waypoint((0.01, 0.0, Z0), LEVEL, 101.0),
        Waypoint((0.01, 0.01, Z0), LEVEL, 102.5),
    ]
    events = s.path_goal(50.0, wps, path_stamp=100.0)
    assert events[-1].status == GoalStatusCode.ACTIVE
    assert s.traj is not None and s.traj.duration == pytest.approx(2.5, abs=DT)
    late = [Waypoint((0.0, 0.0, Z0), LEVEL, 99.0)]
    events = s.path_goal(50.1, late, path_stamp=100.0)
    assert events[0].status == GoalStatusCode.REJECTED and "in the past" in events[0].text
    events = s.path_goal(50.1, [], path_stamp=0.0)
    assert events[0].status == GoalStatusCode.REJECTED and "no poses" in events[0].text


def test_same_inputs_same_outputs() -> None:
    """Determinism is what bag regression relies on."""
    outs = []
    for _ in range(2):
        s = stream()
        s.pose_goal(0.0, (0.0, 0.015, Z0), hk.quaternion_from_rpy(0.0, 0.1, 0.0))
        a, _ = run(s, 0.0, 0.5)
        s.pose_goal(0.5, (0.0, 0.0, Z0), LEVEL)
        b, _ = run(s, 0.5, 1.0)
        outs.append(np.vstack([a, b]))
    assert (outs[0] == outs[1]).all()


def test_a_tick_between_samples_gives_the_motion_at_that_time() -> None:
    """Off the sample grid the setpoint is interpolated (cubic Hermite), not the nearest sample:
    it agrees with the exact inverse kinematics of the planned pose at that instant far better
    than the nearest sample does."""
    s = stream()
    goal = ((0.0, 0.0, Z0), hk.quaternion_from_rpy(0.0, 0.0, 0.6))  # a fast yaw: large rates
    s.pose_goal(0.0, *goal)
    traj = s.traj
    assert traj is not None
    k = int(np.argmax(np.abs(traj.velocities).max(axis=1)))  # the fastest sample
    worst_interp = worst_nearest = 0.0
    for frac in (0.25, 0.45, 0.55, 0.75):
        t = (k + frac) * DT
        sp = s.tick(t)
        # the motion at t, to second order from both neighbouring samples (their mean)
        q0, v0 = traj.angles[k], traj.velocities[k]
        q1, v1 = traj.angles[k + 1], traj.velocities[k + 1]
        a = (v1 - v0) / DT
        from_left = q0 + v0 * frac * DT + 0.5 * a * (frac * DT) ** 2
        from_right = q1 - v1 * (1 - frac) * DT + 0.5 * a * ((1 - frac) * DT) ** 2
        exact = 0.5 * (from_left + from_right)
        nearest = traj.angles[k + 1] if frac >= 0.5 else traj.angles[k]
        worst_interp = max(worst_interp, float(np.abs(np.asarray(sp.angles) - exact).max()))
        worst_nearest = max(worst_nearest, float(np.abs(nearest - exact).max()))
        np.testing.assert_allclose(sp.velocity, v0 + frac * (v1 - v0), rtol=0, atol=1e-12)
    assert float(np.abs(traj.velocities[k]).max()) > 0.2  # rad/s: the test means something
    assert worst_nearest > 1e-4  # the old nearest-sample setpoint was off by this much
    assert worst_interp < 1e-6, worst_interp
    # On the grid it is the sample itself, bit for bit.
    sp = s.tick((k + 2) * DT)
    assert sp.angles == tuple(float(v) for v in traj.angles[k + 2])


def test_cancel_brakes_smoothly_and_ends_with_a_canceled_event() -> None:
    s = GoalStream(G, MotionLimits(), 500.0)
    home = G.home_pose()
    goal = ((0.03, 0.0, home.position[2]), (0.0, 0.0, math.sin(0.1), math.cos(0.1)))
    assert s.pose_goal(0.0, *goal)[0].status == GoalStatusCode.ACTIVE
    angles, _ = run(s, 0.0, 0.3)
    assert s.cancel(0.3, "pose-1")
    assert not s.cancel(0.3, "pose-1"), "already stopping"
    more, ended = run(s, 0.3, 3.0)
    assert [(e.goal_id, e.status, e.text) for e in ended] == [
        ("pose-1", GoalStatusCode.PREEMPTED, "canceled: stopped")
    ]
    q = np.vstack([angles, more])
    assert np.abs(np.diff(q, axis=0)).max() < 3.0 * 0.002 * 1.2  # no jump
    x = s.pose.position[0]
    assert 0.0 < x < 0.03, x  # stopped on the way, not at the goal
    assert s.counts["canceled"] == 1 and s.counts["reached"] == 0


def test_cancel_at_rest_ends_at_once_and_halt_holds() -> None:
    s = GoalStream(G, MotionLimits(), 500.0)
    assert not s.cancel(0.0, "pose-1"), "nothing to cancel"
    home = G.home_pose()
    s.pose_goal(0.0, (0.0, 0.0, home.position[2] + 0.01), (0.0, 0.0, 0.0, 1.0))
    assert s.cancel(0.0, "pose-1")  # before the first tick: the stop is short
    _, ended = run(s, 0.0, 1.0)
    assert [e.text for e in ended] == ["canceled: stopped"] and not s.moving
    assert abs(s.pose.position[2] - home.position[2]) < 1e-4
    s.pose_goal(1.0, (0.0, 0.0, home.position[2] + 0.01), (0.0, 0.0, 0.0, 1.0))
    run(s, 1.0, 0.2)
    assert not s.halt("pose-99") and s.halt("pose-2") and not s.moving
    held, ended = run(s, 1.2, 0.2)
    assert not ended and np.abs(np.diff(held, axis=0)).max() == 0.0


def test_velocity_scaling_and_duration_stretch_a_pose_goal() -> None:
    home = G.home_pose()
    goal = ((0.01, 0.0, home.position[2]), (0.0, 0.0, 0.0, 1.0))
    durations = []
    for kw in ({}, {"velocity_scaling": 0.5}, {"min_duration": 3.0}):
        s = GoalStream(G, MotionLimits(), 500.0)
        ev = s.pose_goal(0.0, *goal, **kw)[0]
        assert ev.status == GoalStatusCode.ACTIVE, ev.text
        assert ev.target is not None and ev.target.distance(hk.Pose(*goal))[0] < 1e-12
        durations.append(s.traj.duration)
    assert durations[1] == pytest.approx(2 * durations[0], abs=0.01)
    assert durations[2] == pytest.approx(3.0, abs=0.01)
    s = GoalStream(G, MotionLimits(), 500.0)
    for kw, word in (({"velocity_scaling": 0.0}, "velocity_scaling"),
                     ({"velocity_scaling": float("nan")}, "velocity_scaling"),
                     ({"min_duration": -1.0}, "duration")):  # fmt: skip
        ev = s.pose_goal(0.0, *goal, **kw)[0]
        assert ev.status == GoalStatusCode.REJECTED and word in ev.text, ev.text


class SlowPlanner:
    """Plans directly, and moves a fake clock on by ``delays`` (one per plan, the last
    repeating), as a loaded machine's planning worker would take that long; ``ticks`` ticks the
    stream meanwhile (the real-time thread goes on while a goal is planned)."""

    def __init__(self, delays: list[float], stream_ref: list[GoalStream]) -> None:
        self.now = 100.0
        self.delays, self.calls, self.ref = delays, 0, stream_ref
        self.last: tuple[float, ...] = ()  #: the last setpoint the stream sent while planning
        self.during: Callable[[], Any] | None = None  #: called once while the next plan runs

    def clock(self) -> float:
        return self.now

    def __call__(self, fn, *args, **kwargs):  # type: ignore[no-untyped-def]
        delay = self.delays[min(self.calls, len(self.delays) - 1)]
        self.calls += 1
        traj = fn(*args, **kwargs)
        during, self.during = self.during, None
        if during is not None:
            during()
        for _ in range(int(round(delay * RATE))):  # the stream is ticked while planning
            self.now += DT
            self.last = self.ref[0].tick(self.now).angles
        return traj


def _slow_stream(delays: list[float]) -> tuple[GoalStream, SlowPlanner]:
    ref: list[GoalStream] = []
    planner = SlowPlanner(delays, ref)
    s = GoalStream(G, MotionLimits(), RATE, planner, clock=planner.clock)
    ref.append(s)
    return s, planner


def _max_step(s: GoalStream, planner: SlowPlanner, seconds: float, before: tuple) -> float:
    """The largest setpoint change per tick from ``before`` on, ticking on the fake clock."""
    prev, worst = np.asarray(before), 0.0
    for _ in range(int(round(seconds * RATE))):
        planner.now += DT
        a = np.asarray(s.tick(planner.now).angles)
        worst = max(worst, float(np.abs(a - prev).max()))
        prev = a
    return worst


CIRCLE = [  # a 1 cm circle in 4 s, from home and back (a timed path: it moves all along)
    Waypoint((0.005 - 0.005 * math.cos(w), 0.005 * math.sin(w), Z0), LEVEL, 0.5 * (k + 1))
    for k, w in enumerate(np.linspace(2.0 * math.pi / 8, 2.0 * math.pi, 8))
]


def test_a_motion_planned_slowly_from_rest_starts_at_its_first_sample() -> None:
    # 3 s of planning: entered at the goal's time, the motion would start 3 s in (a jump)
    s, planner = _slow_stream([3.0])
    before = s.tick(planner.now).angles
    events = s.trajectory_goal(planner.now, CIRCLE)
    assert [e.status for e in events] == [GoalStatusCode.ACTIVE] and planner.calls == 1
    assert s.t0 == pytest.approx(planner.now)  # started when installed
    assert _max_step(s, planner, 4.0, before) < 1e-3  # rad per 2 ms tick: no jump


def test_without_a_clock_a_motion_starts_at_its_goals_time() -> None:
    s = GoalStream(G, MotionLimits(), RATE)
    s.trajectory_goal(5.0, CIRCLE)
    assert s.t0 == 5.0


def test_a_preemption_planned_too_slowly_is_planned_again_from_where_the_motion_got() -> None:
    s, planner = _slow_stream([0.0])
    s.trajectory_goal(planner.now, CIRCLE)
    _max_step(s, planner, 1.0, s.tick(planner.now).angles)  # moving now
    planner.delays, planner.calls = [1.0, 0.01], 0
    goal = ((0.0, 0.01, Z0 + 0.005), LEVEL)
    events = s.pose_goal(planner.now, *goal)
    assert [e.status for e in events] == [GoalStatusCode.PREEMPTED, GoalStatusCode.ACTIVE]
    assert planner.calls == 2  # the first plan came 1 s late: planned again
    assert _max_step(s, planner, 3.0, planner.last) < 2e-3  # max speed: ~1 mrad a tick
    want = hk.inverse(G, hk.Pose(*goal))
    assert np.abs(np.asarray(s.angles) - np.asarray(want)).max() < 1e-9


def test_a_goal_that_can_never_be_planned_in_time_is_rejected_and_the_motion_goes_on() -> None:
    s, planner = _slow_stream([0.0])
    s.trajectory_goal(planner.now, CIRCLE)
    _max_step(s, planner, 0.5, s.tick(planner.now).angles)
    planner.delays, planner.calls = [0.5], 0
    events = s.pose_goal(planner.now, (0.0, 0.01, Z0), LEVEL)
    assert [e.status for e in events] == [GoalStatusCode.REJECTED]
    assert "planned 3 times, and each plan took so long" in events[0].text
    assert planner.calls == 3 and s.moving and s.goal_id == "trajectory-1"


@pytest.mark.parametrize("delays", [[1.0, 0.01], [0.5]])
def test_a_cancel_planned_too_slowly_stops_from_where_the_motion_got(delays: list[float]) -> None:
    # planned again when late; never in time: the setpoint of the moment is held
    s, planner = _slow_stream([0.0])
    s.trajectory_goal(planner.now, CIRCLE)
    _max_step(s, planner, 1.0, s.tick(planner.now).angles)
    planner.delays, planner.calls = delays, 0
    assert s.cancel(planner.now, "trajectory-1")
    assert planner.calls == (2 if len(delays) == 2 else 3)
    assert _max_step(s, planner, 3.0, planner.last) < 1e-3
    assert not s.moving


def test_a_motion_that_ends_while_the_next_is_planned_is_not_jumped_over() -> None:
    s, planner = _slow_stream([0.0])
    s.pose_goal(planner.now, (0.0, 0.0, Z0 + 0.002), LEVEL)  # a short move
    _max_step(s, planner, 0.1, s.tick(planner.now).angles)
    planner.delays, planner.calls = [3.0, 0.0], 0  # it ends during the first plan
    events = s.pose_goal(planner.now, (0.0, 0.01, Z0), LEVEL)
    assert events[-1].status == GoalStatusCode.ACTIVE and planner.calls == 2
    assert _max_step(s, planner, 3.0, planner.last) < 2e-3


def test_a_hold_that_changes_while_a_goal_is_planned_from_rest_is_planned_from_again() -> None:
    s, planner = _slow_stream([0.5, 0.0])
    moved = hk.Pose((0.003, 0.0, Z0), LEVEL)
    planner.during = lambda: s.hold_at(hk.inverse(G, moved), moved)  # e.g. the measured drives
    events = s.pose_goal(planner.now, (0.0, 0.01, Z0), LEVEL)
    assert events[-1].status == GoalStatusCode.ACTIVE and planner.calls == 2
    assert _max_step(s, planner, 3.0, planner.last) < 2e-3


def test_two_cancels_of_one_goal_stop_it_once() -> None:
    s, planner = _slow_stream([0.0])
    s.trajectory_goal(planner.now, CIRCLE)
    _max_step(s, planner, 1.0, s.tick(planner.now).angles)
    inner: list[bool] = []
    planner.during = lambda: inner.append(s.cancel(planner.now, "trajectory-1"))
    outer = s.cancel(planner.now, "trajectory-1")
    assert inner == [True] and outer is False and s.counts["canceled"] == 1 and s.stopping
