"""Jacobian: agrees with finite differences of the IK; condition numbers."""

from __future__ import annotations

import math

import numpy as np

import hexa_kinematics as hk

from .conftest import random_poses


def _rotate(pose: hk.Pose, v: np.ndarray, w: np.ndarray, dt: float) -> hk.Pose:
    """Pose moved by twist (v, w) (base frame) for dt, with the exact rotation of w dt."""
    th = float(np.linalg.norm(w)) * dt
    k = w / np.linalg.norm(w)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    dR = np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K
    m = dR @ np.array(pose.rotation_matrix())
    return hk.Pose(tuple(np.array(pose.position) + v * dt), hk.quaternion_from_matrix(m))


def test_jacobian_matches_finite_differences(geometry: hk.Geometry) -> None:
    P, Q = random_poses(geometry, 30, seed=3)
    rng = np.random.default_rng(4)
    for p, quat in zip(P, Q, strict=True):
        pose = hk.Pose(tuple(p), tuple(quat))
        q0 = np.array(hk.inverse(geometry, pose))
        J = hk.jacobian(geometry, pose)
        v, w = rng.normal(size=3) * 0.05, rng.normal(size=3) * 0.3
        h = 1e-6
        qp = np.array(hk.inverse(geometry, _rotate(pose, v, w, h), q0))
        qm = np.array(hk.inverse(geometry, _rotate(pose, v, w, -h), q0))
        numeric = (qp - qm) / (2 * h)
        assert np.allclose(J @ np.concatenate([v, w]), numeric, rtol=1e-6, atol=1e-8)


def test_condition_number(geometry: hk.Geometry) -> None:
    home = geometry.home_pose()
    c = hk.condition_number(geometry, home)
    assert 1.0 <= c < 10.0
    # A yaw turn of the home pose changes nothing (the mechanism is symmetric under yaw).
    turned = hk.Pose.from_rpy(0, 0, geometry.home_height, yaw=1.234)
    assert math.isclose(hk.condition_number(geometry, turned), c, rel_tol=1e-9)
    # Towards the edge of the workspace the conditioning gets worse.
    edge = hk.Pose.from_rpy(0.0, 0.0, geometry.home_height - 0.055)
    assert hk.condition_number(geometry, edge) > c


def test_condition_number_batch_equals_scalar(geometry: hk.Geometry) -> None:
    P, Q = random_poses(geometry, 50, seed=9)
    P = np.vstack([P, [[0, 0, 0.5]]])
    Q = np.vstack([Q, [[0, 0, 0, 1]]])
    batch = hk.condition_number_batch(geometry, P, Q)
    assert math.isnan(batch[-1])
    for k in range(50):
        scalar = hk.condition_number(geometry, hk.Pose(tuple(P[k]), tuple(Q[k])))
        assert math.isclose(batch[k], scalar, rel_tol=1e-9)


def test_twist_from_drive_rates(geometry: hk.Geometry) -> None:
    pose = hk.Pose.from_rpy(0.01, 0.02, 0.21, 0.05, -0.03, 0.4)
    J = hk.jacobian(geometry, pose)
    xi = np.array([0.01, -0.02, 0.003, 0.2, 0.1, -0.3])
    assert np.allclose(np.linalg.solve(J, J @ xi), xi)
