"""Torque-checked plans, efforts on the setpoints, the payload parameters' check and the
capacity's closed form (docs/dynamics.md, "Torque-feasible plans and capacity maps")."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from hexa_kinematics import Geometry, Pose
from hexa_kinematics.dynamics import DynamicsModel, Payload, gravity_torques, inverse_dynamics
from hexa_kinematics.dynamics.capacity import hold_report, payload_capacity
from hexa_kinematics.dynamics.feasibility import TorqueCheck, check_torques, torque_stretch
from hexa_kinematics.goal_stream import GoalStatusCode, GoalStream
from hexa_kinematics.ik_service_config import PARAMETERS, ConfigError, read_inertia
from hexa_kinematics.motion import MotionLimits
from hexa_kinematics.planner_pool import PlannerPool
from hexa_kinematics.torque_plans import trajectory_torques

MODEL = DynamicsModel.default()
#: fast enough for the motion part of the torques to matter
FAST = MotionLimits(linear_velocity=0.5, linear_acceleration=15.0, linear_jerk=1000.0,
                    drive_velocity=30.0, drive_acceleration=2000.0)
GOAL = ((0.02, 0.0, 0.236), (0.0, 0.0, 0.0, 1.0))


def stream(mass: float, stretch: bool = False, planner: object = None) -> GoalStream:
    model = MODEL.with_payload(Payload.point(mass, (0.0, 0.0, 0.05)))
    return GoalStream(MODEL.geometry, FAST, 500.0, planner,  # type: ignore[arg-type]
                      torque=TorqueCheck.of(model, stretch))


def test_a_goal_within_the_limits_carries_its_torques() -> None:
    st = stream(0.0)
    (ev,) = st.pose_goal(0.0, *GOAL)
    assert ev.status == GoalStatusCode.ACTIVE, ev.text
    traj = st.traj
    assert traj is not None and traj.efforts is not None
    assert traj.efforts.shape == (len(traj), 6)
    k = 20  # on a sample: the effort is the plan's, which is the inverse dynamics there
    sp = st.tick(k * traj.dt)
    assert sp.effort == pytest.approx(traj.efforts[k].tolist(), abs=1e-12)
    v = np.concatenate((traj.linear_velocities[k], traj.angular_velocities[k]))
    a = (np.concatenate((traj.linear_velocities[k + 1], traj.angular_velocities[k + 1]))
         - np.concatenate((traj.linear_velocities[k - 1], traj.angular_velocities[k - 1])))
    direct = inverse_dynamics(st.torque.model, traj.pose(k), v, a / (2 * traj.dt))  # type: ignore[union-attr]
    assert sp.effort == pytest.approx(direct, abs=1e-9)
    half = st.tick((k + 0.5) * traj.dt).effort  # between samples: linear
    assert half == pytest.approx(0.5 * (traj.efforts[k] + traj.efforts[k + 1]), abs=1e-12)
    end = st.tick(10.0)
    assert not st.moving
    held = gravity_torques(st.torque.model, traj.pose(len(traj) - 1))  # type: ignore[union-attr]
    assert end.effort == pytest.approx(held, abs=1e-9)
    assert st.tick(11.0).effort == end.effort  # holding: the gravity torque of the held pose


def test_peak_and_rms_rejections_name_the_drive_time_torque_and_limit() -> None:
    (ev,) = stream(12.0).pose_goal(0.0, *GOAL)
    assert ev.status == GoalStatusCode.REJECTED
    assert "peak torque limit ±10 N·m" in ev.text and "at t = " in ev.text
    assert "drive_" in ev.text and "needs -13.2" in ev.text, ev.text
    (ev,) = stream(3.0).pose_goal(0.0, *GOAL)
    assert ev.status == GoalStatusCode.REJECTED
    assert "RMS over the motion" in ev.text and "continuous torque limit 4 N·m" in ev.text


def test_stretching_slows_a_goal_until_it_fits_and_says_so() -> None:
    st = stream(12.0, stretch=True)
    (ev,) = st.pose_goal(0.0, *GOAL)
    assert ev.status == GoalStatusCode.ACTIVE, ev.text
    assert "slowed to 0.6" in ev.text and "for the drive torques" in ev.text
    traj = st.traj
    assert traj is not None and traj.efforts is not None
    _, _, valid, verdict = trajectory_torques(st.torque.model, traj)  # type: ignore[union-attr]
    assert verdict.feasible and valid.all()
    assert np.abs(traj.efforts).max() <= 10.0
    assert np.sqrt((traj.efforts**2).mean(axis=0)).max() <= 4.0 + 1e-9


def test_what_gravity_alone_breaks_is_rejected_even_when_stretching() -> None:
    (ev,) = stream(20.0, stretch=True).pose_goal(0.0, *GOAL)
    assert ev.status == GoalStatusCode.REJECTED
    assert "gravity alone breaks the limit" in ev.text


def test_paths_are_checked_too() -> None:
    from hexa_kinematics.goal_plans import Waypoint

    wps = [Waypoint((0.02, 0.0, 0.236), (0, 0, 0, 1)), Waypoint((0.0, 0.02, 0.226), (0, 0, 0, 1))]
    (ev,) = stream(12.0).path_goal(0.0, wps)
    assert ev.status == GoalStatusCode.REJECTED and "peak torque" in ev.text
    st = stream(12.0, stretch=True)
    (ev,) = st.trajectory_goal(0.0, [Waypoint(w.position, w.orientation, t)
                                     for w, t in zip(wps, (0.15, 0.3), strict=True)])
    assert ev.status == GoalStatusCode.ACTIVE and "slowed" in ev.text, ev.text
    assert st.traj is not None and st.traj.duration > 0.3  # the times stretched too


def test_the_check_runs_in_the_planning_worker() -> None:
    pool = PlannerPool()
    try:
        st = stream(12.0, planner=pool)
        st.tick(0.0)  # the model is used (and its compiled form cached) here first
        (ev,) = st.pose_goal(0.0, *GOAL)
        assert ev.status == GoalStatusCode.REJECTED and "peak torque" in ev.text
        assert pool.calls == 1
    finally:
        pool.close()
    check = pickle.loads(pickle.dumps(stream(1.0).torque))
    assert check.model.inertia.payload.mass == 1.0


def test_a_new_payload_changes_the_held_effort_and_the_next_plans() -> None:
    st = GoalStream(MODEL.geometry, FAST, 500.0)
    assert st.tick(0.0).effort == ()  # no dynamics: no efforts (the setpoints' effort empty)
    st.set_torque_check(TorqueCheck.of(MODEL))
    light = st.tick(0.0).effort
    heavy_model = MODEL.with_payload(Payload.point(12.0, (0.0, 0.0, 0.05)))
    st.set_torque_check(TorqueCheck.of(heavy_model))
    heavy = st.tick(0.0).effort
    assert heavy == pytest.approx(gravity_torques(heavy_model, st.pose))
    assert abs(heavy[0]) > 10 * abs(light[0])
    (ev,) = st.pose_goal(0.0, *GOAL)
    assert ev.status == GoalStatusCode.REJECTED


def test_check_torques_rules() -> None:
    tau = np.zeros((10, 6))
    ok = np.ones(10, bool)
    assert check_torques(MODEL, tau, ok, 0.01, hold=np.zeros(6)).feasible
    tau[7, 3] = -10.5
    v = check_torques(MODEL, tau, ok, 0.01)
    assert (v.rule, v.drive, v.index, v.time, v.torque, v.limit) == (
        "peak", "drive_b2", 7, pytest.approx(0.07), -10.5, 10.0)
    tau[:] = 4.1
    v = check_torques(MODEL, tau, ok, 0.01)
    assert (v.rule, v.limit) == ("continuous", 4.0) and v.torque == pytest.approx(4.1)
    v = check_torques(MODEL, np.zeros((10, 6)), ok, 0.01, hold=np.array([0, 0, 0, 0, 4.2, 0]))
    assert (v.rule, v.drive, v.index) == ("hold", "drive_a3", 9)
    ok[4] = False
    assert check_torques(MODEL, np.zeros((10, 6)), ok, 0.01).rule == "singular"


def test_torque_stretch_is_the_largest_scale_that_fits() -> None:
    rng = np.random.default_rng(3)
    s = rng.uniform(-2.0, 2.0, (50, 6))
    d = rng.uniform(-20.0, 20.0, (50, 6))
    f = torque_stretch(MODEL, s + d, s)
    assert 0.0 < f < 1.0
    at = s + f * f * d
    peak_ok = np.abs(at).max() <= 10.0 + 1e-9
    rms_ok = np.sqrt((at**2).mean(axis=0)).max() <= 4.0 + 1e-9
    assert peak_ok and rms_ok
    g = (f * 1.001) ** 2  # a little faster breaks one of them
    faster = s + g * d
    assert np.abs(faster).max() > 10.0 or np.sqrt((faster**2).mean(axis=0)).max() > 4.0
    assert torque_stretch(MODEL, s, s) == 1.0
    assert torque_stretch(MODEL, s * 5.0 + d, s * 5.0) == 0.0  # gravity alone breaks it


def test_capacity_is_the_mass_at_which_a_drive_reaches_its_limit() -> None:
    g = Geometry.default()
    rng = np.random.default_rng(1)
    P = np.column_stack([rng.uniform(-0.02, 0.02, (20, 2)), rng.uniform(0.19, 0.24, 20)])
    Q = np.tile([0.0, 0.0, 0.0, 1.0], (20, 1))
    com = (0.01, -0.02, 0.06)
    c = payload_capacity(MODEL, P, Q, com)
    assert c.valid.all() and c.limit == 4.0
    for i in range(20):
        m = float(c.max_payload[i])
        tau = np.abs(gravity_torques(MODEL.with_payload(Payload.point(m, com)), Pose(P[i], Q[i])))
        assert tau.max() == pytest.approx(4.0, rel=1e-9)
        assert int(np.argmax(tau)) == c.limiting_drive[i]
    rep = hold_report(MODEL, P, Q, float(c.max_payload.min()) * 0.99, com)
    assert rep.feasible and rep.max_payload == pytest.approx(c.max_payload.min())
    rep = hold_report(MODEL, P, Q, float(c.max_payload.min()) * 1.01, com)
    assert not rep.feasible and "cannot hold" in rep.message
    far = hold_report(MODEL, [[0.0, 0.0, 0.5]], [[0, 0, 0, 1]], 1.0, com)
    assert not far.feasible and math.isnan(far.max_payload)
    assert g.ring_radius > 0


def values(**changes: object) -> dict[str, object]:
    v = {name: p.default for name, p in PARAMETERS.items()}
    v.update(changes)
    return v


def test_the_payload_parameters_are_checked() -> None:
    ine = read_inertia(values(payload_mass=3.0, payload_com=[0.0, 0.0, 0.05]))
    assert ine.payload.mass == 3.0 and ine.payload.com == (0.0, 0.0, 0.05)
    for bad, word in (
        ({"payload_mass": -1.0}, "payload_mass"),
        ({"payload_mass": math.nan}, "payload_mass"),
        ({"payload_mass": 5000.0}, "payload_mass"),
        ({"payload_com": [0.0, 0.0]}, "payload_com"),
        ({"payload_com": [0.0, math.inf, 0.0]}, "payload_com"),
        ({"payload_inertia": [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]}, "payload_inertia"),
        ({"payload_inertia": [1.0] * 5}, "payload_inertia"),
        ({"inertia_file": "/nonexistent.yaml"}, "inertia_file"),
    ):
        with pytest.raises(ConfigError, match=word):
            read_inertia(values(**bad))
