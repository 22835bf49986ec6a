"""Motion generation (hexa_kinematics.motion): limits, exact endpoints, preemption, rejection."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import hexa_kinematics as hk
from hexa_kinematics.motion import (
    MotionError,
    MotionLimits,
    Trajectory,
    plan_motion,
    plan_path,
)

DT = 0.002
LIM = MotionLimits()
#: Finite differences of the samples against the limits: relative slack (O(dt) estimates).
TOL = 0.02


def angular_rates(quats: np.ndarray, dt: float) -> np.ndarray:
    """Base-frame angular velocity between consecutive samples (N - 1, 3), by scipy's rotations
    (an independent reader of the quaternions, (x, y, z, w) as here)."""
    r = Rotation.from_quat(quats[1:]) * Rotation.from_quat(quats[:-1]).inv()
    return r.as_rotvec() / dt


def platform_peaks(tr: Trajectory) -> dict[str, float]:
    """Peaks of v, a, jerk (linear, angular) and drive v, a, from finite differences only."""
    dt = tr.dt
    v = np.diff(tr.positions, axis=0) / dt
    w = angular_rates(tr.quaternions, dt)
    out: dict[str, float] = {}
    for name, x in (("linear", v), ("angular", w)):
        a = np.diff(x, axis=0) / dt
        j = np.diff(a, axis=0) / dt
        out[f"{name}_velocity"] = float(np.linalg.norm(x, axis=1).max(initial=0.0))
        out[f"{name}_acceleration"] = float(np.linalg.norm(a, axis=1).max(initial=0.0))
        out[f"{name}_jerk"] = float(np.linalg.norm(j, axis=1).max(initial=0.0))
    qd = np.diff(tr.angles, axis=0) / dt
    out["drive_velocity"] = float(np.abs(qd).max(initial=0.0))
    out["drive_acceleration"] = float(np.abs(np.diff(qd, axis=0) / dt).max(initial=0.0))
    return out


def assert_within_limits(tr: Trajectory, lim: MotionLimits, skip: tuple[str, ...] = ()) -> None:
    peaks = platform_peaks(tr)
    for key, value in peaks.items():
        if key in skip:
            continue
        limit = getattr(lim, key)
        assert value <= limit * (1.0 + TOL) + 1e-9, f"{key}: {value:.6g} > {limit:.6g}"


def assert_consistent(tr: Trajectory) -> None:
    """The stored rates agree with the samples; arrays have the documented shapes."""
    n = len(tr)
    assert tr.times.shape == (n,) and tr.positions.shape == (n, 3)
    assert tr.quaternions.shape == (n, 4) and tr.angles.shape == (n, 6)
    assert tr.velocities.shape == (n, 6)
    np.testing.assert_allclose(tr.times, np.arange(n) * tr.dt)
    assert tr.duration == pytest.approx((n - 1) * tr.dt)
    assert np.all(np.sum(tr.quaternions[1:] * tr.quaternions[:-1], axis=1) > 0.0)  # sign-continuous
    if n > 2:
        mid = 0.5 * (tr.velocities[1:] + tr.velocities[:-1])
        fd = np.diff(tr.angles, axis=0) / tr.dt
        assert np.max(np.abs(mid - fd)) <= 1e-2 * max(1.0, float(np.abs(fd).max()))
        vmid = 0.5 * (tr.linear_velocities[1:] + tr.linear_velocities[:-1])
        np.testing.assert_allclose(vmid, np.diff(tr.positions, axis=0) / tr.dt, atol=1e-4)
        wmid = 0.5 * (tr.angular_velocities[1:] + tr.angular_velocities[:-1])
        np.testing.assert_allclose(wmid, angular_rates(tr.quaternions, tr.dt), atol=1e-3)
    assert not tr.angles.flags.writeable


def assert_ends(tr: Trajectory, g: hk.Geometry, start: hk.Pose, goal: hk.Pose, a0) -> None:
    assert tuple(tr.positions[0]) == start.position
    assert tuple(tr.quaternions[0]) == start.quaternion
    np.testing.assert_allclose(tr.angles[0], hk.inverse(g, start, reference=a0), atol=1e-12)
    assert tuple(tr.positions[-1]) == goal.position
    q_end = tr.quaternions[-1]
    assert tuple(q_end) in (goal.quaternion, tuple(-np.asarray(goal.quaternion)))
    ref = tr.angles[-2] if len(tr) > 1 else a0
    exact = hk.inverse(g, goal, reference=ref)
    assert np.max(np.abs(tr.angles[-1] - exact)) <= 1e-12
    np.testing.assert_array_equal(tr.velocities[-1], 0.0)


def random_goal(rng: np.random.Generator, tilt: float = 0.12, yaw: float = 1.0) -> hk.Pose:
    g = hk.Geometry.default()
    while True:
        pose = hk.Pose.from_rpy(
            rng.uniform(-0.035, 0.035),
            rng.uniform(-0.04, 0.025),
            rng.uniform(0.19, 0.245),
            rng.uniform(-tilt, tilt),
            rng.uniform(-tilt, tilt),
            rng.uniform(-yaw, yaw),
        )
        try:
            hk.inverse(g, pose)
            return pose
        except hk.UnreachableError:
            continue


def plan_or_none(g, start, goal, lim, a0, twist=None):
    try:
        return plan_motion(g, start, goal, lim, dt=DT, start_angles=a0, start_twist=twist)
    except MotionError:
        return None


# ------------------------------------------------------------------------------------ limits
def test_limits_defaults_and_mapping() -> None:
    lim = MotionLimits()
    assert lim.linear_velocity == 0.05 and lim.linear_acceleration == 0.5
    assert lim.linear_jerk == 10.0 and lim.angular_velocity == 0.5
    assert lim.angular_acceleration == 5.0 and lim.angular_jerk == 100.0
    assert lim.drive_velocity == 3.0 and lim.drive_acceleration == 40.0
    m = MotionLimits.from_mapping({"linear_velocity": 0.1, "drive_acceleration": 20})
    assert m.linear_velocity == 0.1 and m.drive_acceleration == 20.0 and m.linear_jerk == 10.0
    assert MotionLimits.from_mapping(lim.to_mapping()) == lim


@pytest.mark.parametrize(
    ("data", "words"),
    [
        ({"linear_speed": 1.0}, ["linear_speed", "unknown key", "linear_velocity"]),
        ({"linear_velocity": 0.0}, ["linear_velocity", "> 0"]),
        ({"angular_jerk": -1.0}, ["angular_jerk", "> 0"]),
        ({"drive_velocity": math.nan}, ["drive_velocity", "finite"]),
        ({"drive_acceleration": math.inf}, ["drive_acceleration", "finite"]),
        ({"linear_jerk": "fast"}, ["linear_jerk", "number"]),
        ({"linear_jerk": True}, ["linear_jerk", "number"]),
    ],
)
def test_limits_validation(data, words) -> None:
    with pytest.raises(MotionError) as exc:
        MotionLimits.from_mapping(data)
    for w in words:
        assert w in str(exc.value)
    assert isinstance(exc.value, hk.KinematicsError) and isinstance(exc.value, ValueError)


def test_limits_validated_on_construction() -> None:
    with pytest.raises(MotionError, match="angular_velocity"):
        MotionLimits(angular_velocity=-0.5)


# ----------------------------------------------------------------------- profiles and endpoints
def test_random_goals_respect_limits_and_end_exactly(geometry) -> None:
    rng = np.random.default_rng(7)
    start = geometry.home_pose()
    a0 = geometry.home_angles
    planned = 0
    for _ in range(25):
        goal = random_goal(rng)
        tr = plan_or_none(geometry, start, goal, LIM, a0)
        if tr is None:  # a straight line that leaves the workspace: covered below
            continue
        planned += 1
        assert_within_limits(tr, LIM)
        assert_consistent(tr)
        assert_ends(tr, geometry, start, goal, a0)
        np.testing.assert_array_equal(tr.linear_velocities[[0, -1]], 0.0)
    assert planned >= 20


def test_minimum_jerk_duration_meets_the_binding_limit(geometry) -> None:
    start = geometry.home_pose()
    goal = hk.Pose((0.03, 0.0, start.position[2]))
    tr = plan_motion(geometry, start, goal, LIM, dt=DT, start_angles=geometry.home_angles)
    # Linear speed binds: T = 15/8 * L / v, rounded up to the grid.
    t_min = 1.875 * 0.03 / LIM.linear_velocity
    assert t_min <= tr.duration < t_min + DT + 1e-12
    assert platform_peaks(tr)["linear_velocity"] == pytest.approx(LIM.linear_velocity, rel=1e-3)


def test_zero_length_motion_is_one_sample(geometry) -> None:
    start = geometry.home_pose()
    tr = plan_motion(geometry, start, start, LIM, dt=DT, start_angles=geometry.home_angles)
    assert len(tr) == 1 and tr.duration == 0.0
    assert_ends(tr, geometry, start, start, geometry.home_angles)
    pose, (v, w) = tr.state_at(3.0)
    assert pose == start and v == (0.0, 0.0, 0.0) and w == (0.0, 0.0, 0.0)


def test_first_row_unwrapped_next_to_start_angles(geometry) -> None:
    a0 = np.asarray(geometry.home_angles) + 2.0 * math.pi * np.array([1, 1, 1, 1, 1, 1])
    start = geometry.home_pose()
    goal = hk.Pose.from_rpy(0.0, 0.0, start.position[2], yaw=0.3)
    tr = plan_motion(geometry, start, goal, LIM, dt=DT, start_angles=a0)
    np.testing.assert_allclose(tr.angles[0], a0, atol=1e-12)
    np.testing.assert_allclose(tr.angles[-1] - a0, 0.3, atol=1e-9)


# ------------------------------------------------------------------------------------ rejection
def test_goal_outside_workspace_rejected(geometry) -> None:
    goal = hk.Pose((0.0, 0.0, 0.30))
    with pytest.raises(MotionError) as exc:
        plan_motion(
            geometry, geometry.home_pose(), goal, LIM, dt=DT, start_angles=geometry.home_angles
        )
    msg = str(exc.value)
    assert "sample at t =" in msg and "z=0.3000" not in msg  # the first bad sample, en route
    assert "vertex C" in msg or "carriage" in msg
    assert exc.value.time is not None and exc.value.time > 0.0


def test_line_leaving_the_workspace_rejected(geometry) -> None:
    a = hk.Pose((0.0275, 0.02, 0.242))
    b = hk.Pose((-0.055, 0.035, 0.242))
    qa = hk.inverse(geometry, a)
    hk.inverse(geometry, b)  # both ends are feasible ...
    s = np.linspace(0.0, 1.0, 101)[:, None]
    line = np.asarray(a.position) + s * (np.asarray(b.position) - np.asarray(a.position))
    _, ok = hk.inverse_batch(geometry, line, np.tile([0.0, 0.0, 0.0, 1.0], (101, 1)))
    assert not ok.all()  # ... but the line between them is not
    with pytest.raises(MotionError, match=r"sample at t = \d+\.\d{3} s \(x=") as exc:
        plan_motion(geometry, a, b, LIM, dt=DT, start_angles=qa)
    assert "vertex C" in str(exc.value) or "carriage" in str(exc.value)


def test_malformed_arguments_rejected(geometry) -> None:
    home, a0 = geometry.home_pose(), geometry.home_angles
    goal = hk.Pose((0.01, 0.0, 0.22))
    with pytest.raises(MotionError, match="dt"):
        plan_motion(geometry, home, goal, LIM, dt=0.0, start_angles=a0)
    with pytest.raises(MotionError, match="dt"):
        plan_motion(geometry, home, goal, LIM, dt=math.nan, start_angles=a0)
    with pytest.raises(MotionError, match="start_angles"):
        plan_motion(geometry, home, goal, LIM, dt=DT, start_angles=[0.0] * 5)
    with pytest.raises(MotionError, match="start_angles"):
        plan_motion(geometry, home, goal, LIM, dt=DT, start_angles=[math.nan] * 6)
    with pytest.raises(MotionError, match="start_twist"):
        plan_motion(geometry, home, goal, LIM, dt=DT, start_angles=a0, start_twist=(1.0, 2.0))
    with pytest.raises(MotionError, match="exceeds linear_velocity"):
        plan_motion(
            geometry, home, goal, LIM, dt=DT, start_angles=a0, start_twist=((0.2, 0, 0), (0, 0, 0))
        )
    with pytest.raises(MotionError, match="start pose is infeasible"):
        plan_motion(geometry, hk.Pose((0.0, 0.0, 0.4)), goal, LIM, dt=DT, start_angles=a0)
    with pytest.raises(TypeError):
        plan_motion(geometry, home, (0, 0, 0.2), LIM, dt=DT, start_angles=a0)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------- drive limits
def test_tight_drive_velocity_stretches_time(geometry) -> None:
    start = geometry.home_pose()
    goal = hk.Pose.from_rpy(0.0, 0.0, start.position[2], yaw=1.0)
    a0 = geometry.home_angles
    free = plan_motion(geometry, start, goal, LIM, dt=DT, start_angles=a0)
    assert platform_peaks(free)["drive_velocity"] > 0.49  # pure yaw: every drive at omega
    tight = MotionLimits(drive_velocity=0.25)
    tr = plan_motion(geometry, start, goal, tight, dt=DT, start_angles=a0)
    assert tr.duration > 1.9 * free.duration
    assert np.abs(tr.velocities).max() <= 0.25 * (1 + 1e-9)
    assert_within_limits(tr, tight)
    assert_ends(tr, geometry, start, goal, a0)


def test_tight_drive_acceleration_stretches_time(geometry) -> None:
    start = geometry.home_pose()
    goal = hk.Pose.from_rpy(0.02, -0.01, 0.225, roll=0.05)
    a0 = geometry.home_angles
    free = plan_motion(geometry, start, goal, LIM, dt=DT, start_angles=a0)
    peak = platform_peaks(free)["drive_acceleration"]
    tight = MotionLimits(drive_acceleration=peak / 4.0)
    tr = plan_motion(geometry, start, goal, tight, dt=DT, start_angles=a0)
    assert tr.duration > 1.5 * free.duration
    assert_within_limits(tr, tight)


def test_unmeetable_drive_limit_gives_up(geometry) -> None:
    start = geometry.home_pose()
    goal = hk.Pose.from_rpy(0.0, 0.0, start.position[2], yaw=1.0)
    with pytest.raises(MotionError, match=r"drive_\w\d velocity .* even after stretching time"):
        plan_motion(
            geometry,
            start,
            goal,
            MotionLimits(drive_velocity=0.01),
            dt=DT,
            start_angles=geometry.home_angles,
        )


# ------------------------------------------------------------------------------- preemption
def _join(a: Trajectory, k: int, b: Trajectory) -> Trajectory:
    cat = {
        name: np.concatenate([getattr(a, name)[: k + 1], getattr(b, name)[1:]])
        for name in (
            "positions",
            "quaternions",
            "angles",
            "velocities",
            "linear_velocities",
            "angular_velocities",
        )
    }
    n = cat["positions"].shape[0]
    return Trajectory(dt=a.dt, times=np.arange(n) * a.dt, arrival_indices=(n - 1,), **cat)


@pytest.mark.parametrize("cut", [0.3, 0.9, 1.6, 2.4])
@pytest.mark.parametrize("second", ["back", "side", "twist"])
def test_preemption_continuous(geometry, cut: float, second: str) -> None:
    start = geometry.home_pose()
    a0 = geometry.home_angles
    goal_a = hk.Pose.from_rpy(0.03, 0.015, 0.23, roll=0.05, yaw=0.8)
    tr_a = plan_motion(geometry, start, goal_a, LIM, dt=DT, start_angles=a0)
    assert cut < tr_a.duration
    k = tr_a.index_at(cut)
    pose, twist = tr_a.state_at(cut)
    assert np.linalg.norm(twist[0]) > 0.0 or np.linalg.norm(twist[1]) > 0.0
    goal_b = {
        "back": start,
        "side": hk.Pose.from_rpy(-0.02, 0.02, 0.21, pitch=-0.05, yaw=0.2),
        "twist": hk.Pose.from_rpy(0.03, 0.015, 0.23, roll=0.05, yaw=-0.4),
    }[second]
    tr_b = plan_motion(
        geometry, pose, goal_b, LIM, dt=DT, start_angles=tr_a.angles[k], start_twist=twist
    )
    assert_ends(tr_b, geometry, pose, goal_b, tr_a.angles[k])
    np.testing.assert_allclose(tr_b.linear_velocities[0], twist[0], atol=1e-12)
    np.testing.assert_allclose(tr_b.angular_velocities[0], twist[1], atol=1e-12)
    np.testing.assert_allclose(tr_b.velocities[0], tr_a.velocities[k], atol=1e-6)
    # The new motion alone respects every limit.
    assert_within_limits(tr_b, LIM)
    assert_consistent(tr_b)
    # Joined: no position jump and no velocity jump beyond one dt of the acceleration limits.
    j = _join(tr_a, k, tr_b)
    dt = DT
    v = np.diff(j.positions, axis=0) / dt
    w = angular_rates(j.quaternions, dt)
    qd = np.diff(j.angles, axis=0) / dt
    assert np.linalg.norm(v[k] - v[k - 1]) <= LIM.linear_acceleration * dt * (1 + TOL)
    assert np.linalg.norm(w[k] - w[k - 1]) <= LIM.angular_acceleration * dt * (1 + TOL)
    assert np.abs(qd[k] - qd[k - 1]).max() <= LIM.drive_acceleration * dt * (1 + TOL)
    # And the joined sequence keeps the velocity and drive limits throughout.
    assert_within_limits(
        j,
        LIM,
        skip=("linear_jerk", "angular_jerk", "linear_acceleration", "angular_acceleration"),
    )


def test_preemption_of_a_preemption(geometry) -> None:
    start, a0 = geometry.home_pose(), geometry.home_angles
    rng = np.random.default_rng(3)
    pose, angles, twist = start, np.asarray(a0), None
    for _ in range(6):
        goal = random_goal(rng, yaw=0.6)
        tr = plan_or_none(geometry, pose, goal, LIM, angles, twist)
        if tr is None:
            continue
        assert_within_limits(tr, LIM)
        t = 0.4 * tr.duration
        k = tr.index_at(t)
        pose, twist = tr.state_at(t)
        angles = tr.angles[k]


def test_blend_only_when_goal_is_the_current_pose(geometry) -> None:
    start = geometry.home_pose()
    tr_a = plan_motion(
        geometry, start, hk.Pose((0.03, 0.0, 0.22)), LIM, dt=DT, start_angles=geometry.home_angles
    )
    k = tr_a.index_at(0.5)
    pose, twist = tr_a.state_at(0.5)
    tr = plan_motion(
        geometry, pose, pose, LIM, dt=DT, start_angles=tr_a.angles[k], start_twist=twist
    )
    assert len(tr) > 10
    assert_ends(tr, geometry, pose, pose, tr_a.angles[k])
    assert_within_limits(tr, LIM)
    np.testing.assert_allclose(tr.linear_velocities[0], twist[0], atol=1e-12)


# -------------------------------------------------------------------------------------- paths
def test_path_arrival_times_honoured(geometry) -> None:
    start, a0 = geometry.home_pose(), geometry.home_angles
    w1 = hk.Pose((0.02, 0.0, 0.22))
    w2 = hk.Pose.from_rpy(0.02, 0.02, 0.22, yaw=0.3)
    w3 = hk.Pose((0.0, 0.0, 0.21))
    tr = plan_path(geometry, start, [(w1, 2.0), (w2, None), (w3, 9.0)], LIM, dt=DT, start_angles=a0)
    i1, i2, i3 = tr.arrival_indices
    assert tr.times[i1] == pytest.approx(2.0, abs=DT / 2)
    assert tr.times[i3] == pytest.approx(9.0, abs=DT / 2)
    assert i1 < i2 < i3 == len(tr) - 1
    for i, w in zip((i1, i2, i3), (w1, w2, w3), strict=True):
        assert tuple(tr.positions[i]) == w.position
        assert np.abs(tr.velocities[i]).max() == 0.0  # corners: stop
    assert_within_limits(tr, LIM)
    assert_consistent(tr)
    assert_ends(tr, geometry, start, w3, a0)


def test_path_too_early_arrival_names_the_earliest_time(geometry) -> None:
    start, a0 = geometry.home_pose(), geometry.home_angles
    w1 = hk.Pose((0.02, 0.0, 0.22))
    w2 = hk.Pose((-0.02, 0.0, 0.22))
    with pytest.raises(MotionError) as exc:
        plan_path(geometry, start, [(w1, None), (w2, 1.0)], LIM, dt=DT, start_angles=a0)
    msg = str(exc.value)
    assert "waypoint 2" in msg and "too early" in msg and "linear_velocity" in msg
    assert exc.value.waypoint == 2
    earliest = exc.value.time
    assert earliest is not None and f"{earliest:.3f} s" in msg
    # The earliest time itself is feasible, and is what "as fast as possible" gives.
    fast = plan_path(geometry, start, [(w1, None), (w2, None)], LIM, dt=DT, start_angles=a0)
    assert fast.duration == pytest.approx(earliest, abs=1e-9)
    ok = plan_path(geometry, start, [(w1, None), (w2, earliest)], LIM, dt=DT, start_angles=a0)
    assert ok.duration == pytest.approx(earliest, abs=1e-9)


def test_path_times_must_increase(geometry) -> None:
    start, a0 = geometry.home_pose(), geometry.home_angles
    w = hk.Pose((0.01, 0.0, 0.22))
    with pytest.raises(MotionError, match="waypoint 2: arrival time"):
        plan_path(geometry, start, [(w, 3.0), (start, 2.0)], LIM, dt=DT, start_angles=a0)
    with pytest.raises(MotionError, match="at least one waypoint"):
        plan_path(geometry, start, [], LIM, dt=DT, start_angles=a0)
    with pytest.raises(MotionError, match="waypoint 1"):
        plan_path(geometry, start, [w], LIM, dt=DT, start_angles=a0)  # type: ignore[list-item]


def test_path_720_degree_yaw_is_continuous(geometry) -> None:
    start, a0 = geometry.home_pose(), np.asarray(geometry.home_angles)
    z = start.position[2]
    wps = [(hk.Pose.from_rpy(0.0, 0.0, z, yaw=math.radians(90.0 * k)), None) for k in range(1, 9)]
    tr = plan_path(geometry, start, wps, LIM, dt=DT, start_angles=a0)
    np.testing.assert_allclose(tr.angles[-1] - a0, 4.0 * math.pi, atol=1e-9)
    step = np.abs(np.diff(tr.angles, axis=0)).max()
    assert step <= LIM.drive_velocity * DT * (1 + 1e-6)
    # One straight run about one axis: passed through without stopping.
    assert np.all(np.abs(tr.angular_velocities[1:-1, 2]) > 0.0)
    assert tr.duration == pytest.approx(1.875 * 4.0 * math.pi / LIM.angular_velocity, abs=DT)
    assert_within_limits(tr, LIM)
    assert_consistent(tr)
    assert_ends(tr, geometry, start, wps[-1][0], a0)


def test_path_720_degree_yaw_with_stops(geometry) -> None:
    start, a0 = geometry.home_pose(), np.asarray(geometry.home_angles)
    z = start.position[2]
    wps = [
        (hk.Pose.from_rpy(0.0, 0.0, z, yaw=math.radians(120.0 * k)), 8.0 * k) for k in range(1, 7)
    ]
    tr = plan_path(geometry, start, wps, LIM, dt=DT, start_angles=a0)
    np.testing.assert_allclose(tr.angles[-1] - a0, 4.0 * math.pi, atol=1e-9)
    assert tr.duration == pytest.approx(48.0)
    assert np.all(np.diff(tr.angles[:, 0]) >= -1e-12)  # monotonic: never unwinds
    assert_within_limits(tr, LIM)


def test_path_preempted(geometry) -> None:
    start, a0 = geometry.home_pose(), geometry.home_angles
    tr_a = plan_motion(
        geometry, start, hk.Pose.from_rpy(0.0, 0.0, 0.22, yaw=0.9), LIM, dt=DT, start_angles=a0
    )
    k = tr_a.index_at(1.0)
    pose, twist = tr_a.state_at(1.0)
    w1 = hk.Pose((0.02, 0.01, 0.22))
    tr = plan_path(
        geometry,
        pose,
        [(w1, None), (start, 8.0)],
        LIM,
        dt=DT,
        start_angles=tr_a.angles[k],
        start_twist=twist,
    )
    np.testing.assert_allclose(tr.angular_velocities[0], twist[1], atol=1e-12)
    assert tr.times[-1] == pytest.approx(8.0)
    assert_within_limits(tr, LIM)
    assert_ends(tr, geometry, pose, start, tr_a.angles[k])


# -------------------------------------------------------------------------------- performance
def test_five_second_motion_plans_fast(geometry) -> None:
    start = geometry.home_pose()
    yaw = 5.0 * LIM.angular_velocity / 1.875  # angular speed binds: T = 5 s
    goal = hk.Pose.from_rpy(0.01, 0.0, start.position[2], yaw=yaw)
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        tr = plan_motion(geometry, start, goal, LIM, dt=DT, start_angles=geometry.home_angles)
        best = min(best, time.perf_counter() - t0)
    assert tr.duration == pytest.approx(5.0, abs=DT)
    assert len(tr) == 2501
    assert best < 0.050, f"planning a 5 s motion at 500 Hz took {best * 1e3:.1f} ms"
