"""The torque check against MuJoCo, the independent engine (mujoco_reference.py): 1,000 planted
random trajectories (random payloads, durations and moves, some infeasible), each checked by
:func:`check_motion`; MuJoCo evaluates every sample of each, and no trajectory it finds over a
limit may be accepted, nor one within the limits rejected (docs/dynamics.md, "Torque-feasible
plans and capacity maps"). Also: a planned goal's efforts against MuJoCo."""

from __future__ import annotations

import numpy as np
import pytest
from mujoco_reference import MujocoReference
from scipy.spatial.transform import Rotation

from hexa_kinematics import JOINT_NAMES, Pose, inverse_batch
from hexa_kinematics.dynamics import DynamicsModel, Payload
from hexa_kinematics.dynamics.feasibility import TorqueCheck, check_motion
from hexa_kinematics.goal_stream import GoalStatusCode, GoalStream
from hexa_kinematics.motion import MotionLimits
from hexa_kinematics.torque_plans import trajectory_motion

BASE = DynamicsModel.default()
TRAJECTORIES = 1000
MARGIN = 1e-6  #: relative: the two engines agree to ~1e-11; closer to a limit is a tie


def quintic(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (10 * u**3 - 15 * u**4 + 6 * u**5, 30 * u**2 - 60 * u**3 + 30 * u**4,
            60 * u - 180 * u**2 + 120 * u**3)


def planted(rng: np.random.Generator) -> tuple[np.ndarray, ...] | None:
    """A rest-to-rest move: a straight line and a rotation about a fixed axis on the quintic,
    sampled at 12-20 points (reachable at every one), or None."""
    k = int(rng.integers(12, 21))
    T = float(rng.uniform(0.05, 0.8))
    p0 = np.array([*rng.uniform(-0.02, 0.02, 2), rng.uniform(0.19, 0.24)])
    dp = rng.normal(0.0, 0.02, 3)
    r0 = Rotation.from_rotvec(rng.normal(0.0, 0.08, 3))
    rv = rng.normal(0.0, 0.15, 3)
    u = np.linspace(0.0, 1.0, k)
    s, s1, s2 = quintic(u)
    s1, s2 = s1 / T, s2 / T**2
    P = p0 + s[:, None] * dp
    Q = (Rotation.from_rotvec(s[:, None] * rv) * r0).as_quat()
    tw = np.hstack((s1[:, None] * dp, s1[:, None] * rv))
    ac = np.hstack((s2[:, None] * dp, s2[:, None] * rv))
    _, ok = inverse_batch(BASE.geometry, P, Q.copy())
    return (P, Q, tw, ac, np.array(T / (k - 1))) if ok.all() else None


def test_no_infeasible_trajectory_is_accepted() -> None:
    rng = np.random.default_rng(2024)
    counts = {"accepted": 0, "rejected": 0}
    rules: set[str] = set()
    checked = 0
    while checked < TRAJECTORIES:
        traj = planted(rng)
        if traj is None:
            continue
        P, Q, tw, ac, dt = traj
        mass = float(rng.uniform(0.0, 16.0))
        com = tuple(rng.normal(0.0, [0.02, 0.02, 0.04]))
        model = BASE.with_payload(Payload.point(mass, com))
        tau, _, valid, verdict = check_motion(model, P, Q, tw, ac, float(dt))
        ref = MujocoReference(model)
        truth = np.array([ref.inverse_dynamics(Pose(P[i], Q[i]), tw[i], ac[i])[0]
                          for i in range(P.shape[0])])
        hold = ref.inverse_dynamics(Pose(P[-1], Q[-1]))[0]
        np.testing.assert_allclose(tau, truth, rtol=0, atol=1e-8 * max(1.0, np.abs(truth).max()))
        drive = model.inertia.drive
        ratios = (np.abs(truth).max() / drive.torque_limit_peak,
                  np.sqrt((truth**2).mean(axis=0)).max() / drive.torque_limit_continuous,
                  np.abs(hold).max() / drive.torque_limit_continuous)
        worst = max(ratios)
        checked += 1
        if abs(worst - 1.0) < MARGIN:
            continue  # a tie: either answer is right
        assert valid.all()
        assert verdict.feasible == (worst < 1.0), (verdict, ratios)
        if not verdict.feasible:
            rule = ("peak", "continuous", "hold")[int(np.argmax(np.array(ratios) > 1.0))]
            assert verdict.rule == rule, (verdict, ratios)
            rules.add(rule)
            # the reason's torque is MuJoCo's at the time it names
            if rule == "peak":
                d = JOINT_NAMES.index(verdict.drive)
                assert verdict.torque == pytest.approx(truth[verdict.index, d], abs=1e-7)
        counts["accepted" if verdict.feasible else "rejected"] += 1
    assert min(counts.values()) > 200, counts  # both kinds, many of each
    assert rules == {"peak", "continuous", "hold"}, rules


def test_a_planned_goals_efforts_are_mujocos_torques() -> None:
    model = BASE.with_payload(Payload(4.0, (0.01, 0.0, 0.05), (0.02, 0.02, 0.01, 0, 0, 0)))
    fast = MotionLimits(linear_velocity=0.3, linear_acceleration=5.0, linear_jerk=500.0,
                        angular_velocity=2.0, angular_acceleration=30.0, angular_jerk=2000.0,
                        drive_velocity=30.0, drive_acceleration=2000.0)
    st = GoalStream(BASE.geometry, fast, 500.0, torque=TorqueCheck.of(model))
    q = Rotation.from_euler("xyz", [0.1, -0.05, 0.3]).as_quat()
    (ev,) = st.pose_goal(0.0, (0.01, -0.01, 0.23), tuple(q))
    assert ev.status == GoalStatusCode.ACTIVE, ev.text
    traj = st.traj
    assert traj is not None and traj.efforts is not None
    tw, ac = trajectory_motion(traj)
    ref = MujocoReference(model)
    peak = np.abs(traj.efforts).max()
    for k in np.linspace(1, len(traj) - 2, 25).astype(int):
        # (its accelerations: central differences of its twist, second order in dt)
        exact, _ = ref.inverse_dynamics(traj.pose(k), tw[k], ac[k])
        assert traj.efforts[k] == pytest.approx(exact, abs=1e-8 * peak)
    held, _ = ref.inverse_dynamics(traj.pose(len(traj) - 1))
    assert traj.efforts[-1] == pytest.approx(held, abs=1e-9 * peak)
