"""GoalStream: the ROS-free goal logic of ik_service, driven with explicit times (no clock)."""

from __future__ import annotations

import math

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
