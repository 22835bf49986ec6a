"""plan_timed_path: smooth through every pose at its time, every sample checked."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hexa_kinematics as hk
from hexa_kinematics.goal_stream import GoalStatusCode, GoalStream, Waypoint
from hexa_kinematics.motion import MotionError, MotionLimits
from hexa_kinematics.timed_path import plan_timed_path

DT = 0.002
G = hk.Geometry.default()
HOME = G.home_pose()
Z0 = HOME.position[2]
A0 = hk.inverse(G, HOME)


def circle(freq: float = 0.35, radius: float = 0.02, turns: int = 2, step: float = 0.05):
    period, w = 1.0 / freq, 2 * math.pi * freq
    total = turns * period

    def smooth(s: float) -> float:
        s = min(max(s, 0.0), 1.0)
        return s**3 * (10 - 15 * s + 6 * s * s)

    out = []
    for k in range(1, int(round(total / step)) + 1):
        t = k * step
        env = smooth(t / period) * smooth((total - t) / period)
        q = hk.quaternion_from_rpy(-env * 0.08 * math.sin(w * t), env * 0.08 * math.cos(w * t), 0)
        out.append(
            (hk.Pose((env * radius * math.cos(w * t), env * radius * math.sin(w * t), Z0), q), t)
        )
    return out


def test_passes_through_every_pose_at_its_time_and_is_smooth() -> None:
    samples = circle()
    tr = plan_timed_path(G, HOME, samples, MotionLimits(), dt=DT, start_angles=A0)
    assert tr.duration == pytest.approx(samples[-1][1], abs=DT / 2)
    for (pose, t), k in zip(samples, tr.arrival_indices, strict=True):
        assert k == round(t / DT)
        assert np.abs(tr.positions[k] - pose.position).max() < 1e-9
        assert abs(abs(float(np.dot(tr.quaternions[k], pose.quaternion))) - 1.0) < 1e-9
    # Smooth: the drive accelerations stay bounded (no stop-and-go at the poses).
    acc = np.diff(tr.velocities, axis=0) / DT
    assert np.abs(acc).max() < MotionLimits().drive_acceleration
    # Never stops between poses: platform speed stays high in the middle of the run.
    speed = np.linalg.norm(tr.linear_velocities, axis=1)
    mid = speed[len(speed) // 3 : 2 * len(speed) // 3]
    assert mid.min() > 0.5 * mid.max()
    assert np.abs(tr.velocities[-1]).max() == 0.0
    # Angles are the IK of the poses.
    k = len(tr.times) // 2
    want = hk.inverse(G, tr.pose(k), tr.angles[k - 1])
    assert np.abs(np.asarray(want) - tr.angles[k]).max() < 1e-9


def test_full_yaw_turn_is_continuous() -> None:
    samples = [
        (hk.Pose((0, 0, Z0), hk.quaternion_from_rpy(0, 0, math.radians(a))), 2.0 * i)
        for i, a in enumerate((90, 180, 270, 360), start=1)
    ]
    lim = MotionLimits.from_mapping({"angular_velocity": 2.0})
    tr = plan_timed_path(G, HOME, samples, lim, dt=DT, start_angles=A0)
    assert np.abs(np.diff(tr.angles, axis=0)).max() < 0.02
    # One full turn of the platform: the drives end one period away from where they started.
    assert not np.allclose(tr.angles[-1], tr.angles[0], atol=0.1)


def test_too_fast_is_rejected_with_the_limit_and_time() -> None:
    samples = [(hk.Pose((0.03, 0.0, Z0), (0, 0, 0, 1)), 0.2)]
    with pytest.raises(MotionError, match=r"linear_velocity .* exceeds the limit .* at t = "):
        plan_timed_path(G, HOME, samples, MotionLimits(), dt=DT, start_angles=A0)


@pytest.mark.parametrize(
    ("samples", "match"),
    [
        ([], "no poses"),
        ([(HOME, 1.0), (HOME, 1.0)], "not after the previous"),
        ([(HOME, math.nan)], "finite"),
        ([("pose", 1.0)], "must be a Pose"),
        ([(hk.Pose((0, 0, Z0 + 0.3), (0, 0, 0, 1)), 30.0)], "unreachable|rejected"),
    ],
)
def test_bad_input_is_rejected(samples: list, match: str) -> None:
    with pytest.raises(MotionError, match=match):
        plan_timed_path(G, HOME, samples, MotionLimits(), dt=DT, start_angles=A0)


def test_goal_stream_trajectory_goal_needs_every_time() -> None:
    s = GoalStream(G, MotionLimits(), 500.0)
    ev = s.trajectory_goal(0.0, [Waypoint((0.01, 0, Z0), (0, 0, 0, 1), 0.0)])
    assert ev[0].status == GoalStatusCode.REJECTED and "has no time" in ev[0].text
    ev = s.trajectory_goal(0.0, [Waypoint(p.position, p.quaternion, t) for p, t in circle()])
    assert ev[-1].status == GoalStatusCode.ACTIVE and ev[-1].goal_id == "trajectory-2"


def test_vectorised_quaternions_match_the_scalar_function() -> None:
    from hexa_kinematics.timed_path import _quaternions_from_rpy

    rng = np.random.default_rng(3)
    rpy = rng.uniform(-3.0, 3.0, (50, 3))
    want = np.array([hk.quaternion_from_rpy(*r) for r in rpy])
    assert np.abs(_quaternions_from_rpy(rpy) - want).max() < 1e-15
