"""The compiled fast path (_fastkin.c) agrees with the pure-Python reference."""

from __future__ import annotations

import importlib
import math

import numpy as np
import pytest

import hexa_kinematics as hk

from .conftest import random_poses

# The package re-exports the functions under the module names, so fetch the modules themselves.
fwd_mod = importlib.import_module("hexa_kinematics.forward")
inv_mod = importlib.import_module("hexa_kinematics.inverse")

pytestmark = pytest.mark.skipif(not inv_mod.COMPILED, reason="_fastkin extension not built")


def test_inverse_fast_equals_python(geometry: hk.Geometry) -> None:
    rng = np.random.default_rng(21)
    n = 4000
    P = np.column_stack(
        [rng.uniform(-0.07, 0.07, n), rng.uniform(-0.07, 0.07, n), rng.uniform(0.1, 0.3, n)]
    )
    Q = rng.normal(size=(n, 4)) * [0.06, 0.06, 1.0, 1.0]
    Q /= np.linalg.norm(Q, axis=1, keepdims=True)
    refs = np.array(geometry.home_angles) + rng.uniform(-20, 20, (n, 6))
    ok = 0
    for k in range(n):
        pose = hk.Pose(tuple(P[k]), tuple(Q[k]))
        ref = tuple(refs[k]) if k % 2 else None
        try:
            expected = inv_mod.inverse_py(geometry, pose, ref)
        except hk.UnreachableError as exc:
            with pytest.raises(hk.UnreachableError) as info:
                hk.inverse(geometry, pose, ref)
            assert str(info.value) == str(exc)
            continue
        ok += 1
        got = hk.inverse(geometry, pose, ref)
        assert type(got) is tuple and len(got) == 6
        # a few ulps of angles up to ~26 rad: the C atan2 (within ~1 ulp) is not libm's
        assert max(abs(a - b) for a, b in zip(got, expected, strict=True)) < 2e-14
    assert 0.05 * n < ok < 0.95 * n


def test_inverse_fast_path_with_limits_and_no_cone() -> None:
    home = hk.Geometry().home_angles
    g = hk.Geometry(joint_cone_limit=None, drive_limits=tuple((h - 0.1, h + 0.1) for h in home))
    h = g.home_height
    assert hk.inverse(g, hk.Pose.from_rpy(0, 0, h, yaw=0.05)) == pytest.approx(
        inv_mod.inverse_py(g, hk.Pose.from_rpy(0, 0, h, yaw=0.05)), abs=1e-12
    )
    with pytest.raises(hk.UnreachableError, match="drive limits"):
        hk.inverse(g, hk.Pose.from_rpy(0, 0, h, yaw=0.15))


def test_bad_references_still_raise(geometry: hk.Geometry) -> None:
    home = geometry.home_pose()
    for bad in ([0.0] * 5, [math.nan] * 6, ["a"] * 6, 3.0):
        with pytest.raises(ValueError):
            hk.inverse(geometry, home, bad)  # type: ignore[arg-type]
    assert hk.inverse(geometry, home, list(geometry.home_angles)) == pytest.approx(
        geometry.home_angles, abs=1e-12
    )
    assert hk.inverse(geometry, home, np.array(geometry.home_angles)) == pytest.approx(
        geometry.home_angles, abs=1e-12
    )


def test_forward_fast_equals_python(geometry: hk.Geometry) -> None:
    P, Q = random_poses(geometry, 500, seed=31, tilt_deg=20.0)
    for k, (p, quat) in enumerate(zip(P, Q, strict=True)):
        pose = hk.Pose(tuple(p), tuple(quat))
        q = hk.inverse(geometry, pose)
        seed = None if k % 3 == 0 else pose
        a = hk.forward(geometry, q, seed)
        b = fwd_mod.forward_py(geometry, q, seed)
        dt, dr = a.distance(b)
        assert dt < 1e-12 and dr < 1e-12
        assert a.quaternion[3] >= 0.0


def test_forward_fast_falls_back(geometry: hk.Geometry) -> None:
    with pytest.raises(ValueError, match="finite"):
        hk.forward(geometry, [0, 0, 0, 0, 0, math.nan])
    q = [2.024, -0.832, 5.422, 1.758, 1.922, 4.504]  # no assembly mode
    with pytest.raises(hk.UnreachableError, match="assembly"):
        hk.forward(geometry, q, geometry.home_pose())
