"""Forward kinematics: round trips, branch tracking, and completeness of forward_all."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import fsolve

import hexa_kinematics as hk
from hexa_kinematics.forward import forward_py as fwd_py

from .conftest import random_poses


def assert_same_pose(a: hk.Pose, b: hk.Pose, tol: float = 1e-9) -> None:
    dt, dr = a.distance(b)
    assert dt < tol and dr < tol, (a, b, dt, dr)


def test_round_trip_over_the_workspace(geometry: hk.Geometry) -> None:
    P, Q = random_poses(geometry, 400, seed=11, tilt_deg=20.0)
    for p, quat in zip(P, Q, strict=True):
        pose = hk.Pose(tuple(p), tuple(quat))
        q = hk.inverse(geometry, pose)
        assert_same_pose(hk.forward(geometry, q), pose)  # no seed
        assert_same_pose(hk.forward(geometry, q, seed=pose), pose)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    x=st.floats(-0.06, 0.06),
    y=st.floats(-0.06, 0.06),
    z=st.floats(0.12, 0.3),
    roll=st.floats(-0.5, 0.5),
    pitch=st.floats(-0.5, 0.5),
    yaw=st.floats(-4 * math.pi, 4 * math.pi),
)
def test_round_trip_property(
    x: float, y: float, z: float, roll: float, pitch: float, yaw: float
) -> None:
    g = hk.Geometry.default()
    pose = hk.Pose.from_rpy(x, y, z, roll, pitch, yaw)
    try:
        q = hk.inverse(g, pose)
    except hk.UnreachableError:
        assume(False)
        return
    assert_same_pose(hk.forward(g, q), pose)


def test_random_continuous_path_never_jumps_branch(geometry: hk.Geometry) -> None:
    t = np.linspace(0.0, 20.0, 4001)
    h = geometry.home_height
    path = np.column_stack(
        [
            0.015 * np.sin(0.7 * t) + 0.004 * np.sin(2.3 * t),
            0.015 * np.cos(0.5 * t) - 0.004 * np.sin(1.9 * t),
            h + 0.012 * np.sin(0.9 * t + 0.3),
            np.radians(6) * np.sin(1.1 * t),
            np.radians(6) * np.cos(0.8 * t + 1.0),
            0.6 * t,  # more than a full yaw turn
        ]
    )
    q = None
    est = None
    for row in path:
        pose = hk.Pose.from_rpy(*row)
        q = hk.inverse(geometry, pose, q)
        est = hk.forward(geometry, q, seed=est)
        assert_same_pose(est, pose)


def test_forward_rejects_bad_angles(geometry: hk.Geometry) -> None:
    with pytest.raises(ValueError, match="finite"):
        hk.forward(geometry, [0, 0, 0, 0, 0, math.nan])
    with pytest.raises(ValueError, match="6 drive angles"):
        hk.forward(geometry, [0, 1])
    with pytest.raises(TypeError):
        hk.forward(geometry, geometry.home_angles, seed=(0, 0, 0.2))  # type: ignore[arg-type]


def _vertices(g: hk.Geometry, pose: hk.Pose) -> np.ndarray:
    m = np.array(pose.rotation_matrix())
    return np.array([np.array(pose.position) + m @ [cx, cy, 0.0] for cx, cy in g.vertices_local])


def multistart_roots(g: hk.Geometry, q: np.ndarray, n: int = 9) -> list[np.ndarray]:
    """Independent dense search: fsolve from an n^3 grid of phi seeds on the seed's equations."""
    R, rod, a = g.ring_radius, g.rod_length, g.platform_side
    A = [np.array([R * np.cos(q[2 * i]), R * np.sin(q[2 * i]), 0.0]) for i in range(3)]
    B = [np.array([R * np.cos(q[2 * i + 1]), R * np.sin(q[2 * i + 1]), 0.0]) for i in range(3)]
    N = [(A[i] + B[i]) / 2 for i in range(3)]
    r = [math.sqrt(rod**2 - (np.linalg.norm(A[i] - B[i]) / 2) ** 2) for i in range(3)]
    e = [np.cross((A[i] - B[i]) / np.linalg.norm(A[i] - B[i]), [0, 0, 1.0]) for i in range(3)]

    def C(phi: np.ndarray) -> list[np.ndarray]:
        return [
            N[i] + r[i] * (np.cos(phi[i]) * e[i] + np.sin(phi[i]) * np.array([0, 0, 1.0]))
            for i in range(3)
        ]

    def F(phi: np.ndarray) -> list[float]:
        c = C(phi)
        return [float(np.sum((c[i] - c[j]) ** 2) - a * a) for i, j in ((0, 1), (1, 2), (2, 0))]

    roots: list[np.ndarray] = []
    grid = np.linspace(0.05, math.pi - 0.05, n)
    for p1 in grid:
        for p2 in grid:
            for p3 in grid:
                sol, info, ier, _ = fsolve(F, [p1, p2, p3], full_output=True, xtol=1e-13)
                if ier != 1 or max(abs(v) for v in F(sol)) > 1e-14:
                    continue
                c = np.array(C(sol))
                if (c[:, 2] <= 1e-9).any():
                    continue
                if not any(np.abs(c - o).max() < 1e-7 for o in roots):
                    roots.append(c)
    return roots


@pytest.mark.parametrize("seed", range(6))
def test_forward_all_finds_every_mode(geometry: hk.Geometry, seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    if seed < 4:
        P, Q = random_poses(geometry, 1, seed=200 + seed, tilt_deg=25.0)
        q = np.array(hk.inverse(geometry, hk.Pose(tuple(P[0]), tuple(Q[0]))))
    else:  # arbitrary angles in the cyclic order, not from a known pose
        q = np.array(geometry.home_angles) + rng.uniform(-0.35, 0.35, 6)
    modes = hk.forward_all(geometry, q)
    found = [_vertices(geometry, m) for m in modes]
    # Every mode is a real assembly: rods of length l, sides a, above the base.
    R, rod = geometry.ring_radius, geometry.rod_length
    for c in found:
        assert (c[:, 2] > 0).all()
        for i in range(3):
            for k in (2 * i, 2 * i + 1):
                a = np.array([R * math.cos(q[k]), R * math.sin(q[k]), 0.0])
                assert abs(np.linalg.norm(c[i] - a) - rod) < 1e-10
        for i, j in ((0, 1), (1, 2), (2, 0)):
            assert abs(np.linalg.norm(c[i] - c[j]) - geometry.platform_side) < 1e-10
    reference = multistart_roots(geometry, q)
    assert reference, "the dense search should find at least the working mode"
    for c in reference:
        assert any(np.abs(c - f).max() < 1e-6 for f in found), (q, c)
    assert len(found) == len(reference)
    assert len(found) <= 8


def test_forward_all_contains_the_pose(geometry: hk.Geometry) -> None:
    pose = hk.Pose.from_rpy(0.02, -0.01, 0.2, 0.1, -0.05, 1.0)
    modes = hk.forward_all(geometry, hk.inverse(geometry, pose))
    assert min(m.distance(pose)[0] + m.distance(pose)[1] for m in modes) < 1e-9


def test_no_assembly_raises(geometry: hk.Geometry) -> None:
    # Found by a random search: six angles in cyclic order for which no platform fits.
    q = [2.024, -0.832, 5.422, 1.758, 1.922, 4.504]
    assert hk.forward_all(geometry, q) == []
    with pytest.raises(hk.UnreachableError, match="assembly"):
        hk.forward(geometry, q)


def test_forward_round_trip_to_rounding(geometry: hk.Geometry) -> None:
    """Issue 15: IK angles back through FK land on the pose to ~1e-15, from the pose itself and
    from seeds moved by 1e-6 and 1e-3 (a step under 1e-6 once stopped Newton at ~1e-12)."""
    P, Q = random_poses(geometry, 1000, seed=15)
    rng = np.random.default_rng(16)
    worst = 0.0
    for p, q in zip(P, Q, strict=True):
        pose = hk.Pose(tuple(p), tuple(q))
        angles = hk.inverse(geometry, pose)
        for eps in (0.0, 1e-6, 1e-3):
            mq = q + rng.normal(0.0, eps, 4)
            seed = hk.Pose(tuple(p + rng.normal(0.0, eps, 3)), tuple(mq / np.linalg.norm(mq)))
            for fk in (hk.forward, fwd_py):
                dt, dr = fk(geometry, angles, seed).distance(pose)
                worst = max(worst, dt, dr)
    assert worst < 1e-13, worst
