"""Shared fixtures for the hexa_kinematics core tests (plain pytest, no ROS)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import hexa_kinematics as hk

# Test oracles beside the tests (mujoco_reference) import by name.
HERE = str(Path(__file__).resolve().parent)
if HERE not in sys.path:
    sys.path.insert(0, HERE)


@pytest.fixture(scope="session")
def geometry() -> hk.Geometry:
    return hk.Geometry.default()


def random_poses(
    g: hk.Geometry, n: int, seed: int = 0, tilt_deg: float = 15.0
) -> tuple[np.ndarray, np.ndarray]:
    """Feasible random poses (positions, quaternions) spread over the workspace."""
    rng = np.random.default_rng(seed)
    pos: list[np.ndarray] = []
    quat: list[np.ndarray] = []
    while sum(len(p) for p in pos) < n:
        m = 4 * n
        P = np.column_stack(
            [rng.uniform(-0.06, 0.06, m), rng.uniform(-0.06, 0.06, m), rng.uniform(0.14, 0.28, m)]
        )
        t = np.radians(tilt_deg)
        rpy = np.column_stack(
            [rng.uniform(-t, t, m), rng.uniform(-t, t, m), rng.uniform(-np.pi, np.pi, m)]
        )
        Q = np.array([hk.quaternion_from_rpy(*r) for r in rpy])
        _, ok = hk.inverse_batch(g, P, Q)
        pos.append(P[ok])
        quat.append(Q[ok])
    return np.concatenate(pos)[:n], np.concatenate(quat)[:n]
