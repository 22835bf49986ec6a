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
    assert s.counts == {"accepted": 1, "rejected": 0, "reached": 1, "preempted": 0}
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
