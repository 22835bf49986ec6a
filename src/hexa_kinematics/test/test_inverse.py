"""Inverse kinematics: known values, constraints, unwrapping, batch = scalar."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hexa_kinematics as hk
from hexa_kinematics.inverse import TAU

from .conftest import random_poses


def deg(q: tuple[float, ...] | np.ndarray) -> list[float]:
    return [math.degrees(v) for v in q]


def test_home_carriage_positions(geometry: hk.Geometry) -> None:
    # docs/mechanism.md: B1 0, A3 60, B2 120, A1 180, B3 240, A2 300 degrees.
    q = hk.inverse(geometry, geometry.home_pose())
    expected = {
        "drive_a1": 180,
        "drive_b1": 0,
        "drive_a2": 300,
        "drive_b2": 120,
        "drive_a3": 60,
        "drive_b3": 240,
    }
    for name, v in zip(hk.JOINT_NAMES, q, strict=True):
        assert abs(math.degrees(v) - expected[name]) < 1e-9, name


def test_ik_satisfies_rod_lengths(geometry: hk.Geometry) -> None:
    """Independent check: every rod joins its carriage and its vertex with length l."""
    P, Q = random_poses(geometry, 200, seed=1)
    R, rod = geometry.ring_radius, geometry.rod_length
    for p, quat in zip(P, Q, strict=True):
        pose = hk.Pose(tuple(p), tuple(quat))
        q = hk.inverse(geometry, pose)
        m = np.array(pose.rotation_matrix())
        for i, (cx, cy) in enumerate(geometry.vertices_local):
            c = p + m @ np.array([cx, cy, 0.0])
            for k in (2 * i, 2 * i + 1):
                a = np.array([R * math.cos(q[k]), R * math.sin(q[k]), 0.0])
                assert abs(np.linalg.norm(c - a) - rod) < 1e-12


def test_yaw_shifts_all_angles_equally(geometry: hk.Geometry) -> None:
    h = geometry.home_height
    q0 = np.array(hk.inverse(geometry, hk.Pose.from_rpy(0, 0, h)))
    q1 = np.array(hk.inverse(geometry, hk.Pose.from_rpy(0, 0, h, yaw=0.3)))
    assert np.allclose(q1 - q0, 0.3, atol=1e-12)


def test_720_degree_yaw_sweep_is_continuous(geometry: hk.Geometry) -> None:
    h = geometry.home_height
    yaws = np.linspace(0.0, 4 * math.pi, 1441)
    ref = None
    seq = []
    for yaw in yaws:
        ref = hk.inverse(geometry, hk.Pose.from_rpy(0.01, 0.0, h, 0.05, 0.0, float(yaw)), ref)
        seq.append(ref)
    q = np.array(seq)
    assert np.abs(np.diff(q, axis=0)).max() < math.radians(1.0)
    # Two full turns: every drive advanced by 4 pi.
    assert np.allclose(q[-1] - q[0], 4 * math.pi, atol=1e-9)
    # Batch with continuous=True gives the same sequence.
    P = np.tile([0.01, 0.0, h], (len(yaws), 1))
    Q = np.array([hk.quaternion_from_rpy(0.05, 0.0, y) for y in yaws])
    qb, ok = hk.inverse_batch(geometry, P, Q, continuous=True)
    assert ok.all()
    assert np.allclose(qb, q, atol=1e-9)


def test_unwrap_next_to_reference(geometry: hk.Geometry) -> None:
    home = np.array(geometry.home_angles)
    ref = home + TAU * np.array([1, -2, 0, 3, 1, 0])
    q = np.array(hk.inverse(geometry, geometry.home_pose(), ref))
    assert np.allclose(q, ref, atol=1e-12)
    with pytest.raises(ValueError, match="6 finite"):
        hk.inverse(geometry, geometry.home_pose(), [0, 0, 0, 0, 0, math.nan])
    with pytest.raises(ValueError, match="6 drive angles"):
        hk.inverse(geometry, geometry.home_pose(), [0, 0, 0])


@pytest.mark.parametrize(
    ("pose", "constraint", "vertex"),
    [
        (hk.Pose.from_rpy(0, 0, 0.40), "height", 1),
        (hk.Pose.from_rpy(0, 0, -0.1), "height", 1),
        (hk.Pose.from_rpy(0, 0, 0.0), "height", 1),
        (hk.Pose.from_rpy(0.5, 0, 0.2), "circle intersection", None),
        (hk.Pose.from_rpy(0, 0, 0.33), "circle intersection", 1),
        (hk.Pose.from_rpy(0, 0, 0.3, roll=math.radians(90)), "height", 1),
    ],
)
def test_unreachable_names_vertex_and_constraint(
    geometry: hk.Geometry, pose: hk.Pose, constraint: str, vertex: int | None
) -> None:
    with pytest.raises(hk.UnreachableError) as info:
        hk.inverse(geometry, pose)
    err = info.value
    assert err.constraint == constraint
    if vertex is not None:
        assert err.vertex == vertex
    assert err.vertex in (1, 2, 3)
    assert f"C{err.vertex}" in str(err) and constraint in str(err)
    assert isinstance(err, ValueError)


def test_rising_platform_hits_gap_then_order(geometry: hk.Geometry) -> None:
    # Level and centred, gamma shrinks as z grows; the B1-A3 gap is 2 gamma - 120 deg, so the
    # 15 deg gap binds at gamma = 67.5 deg and the order breaks below gamma = 60 deg.
    R, rod, d = geometry.ring_radius, geometry.rod_length, geometry.platform_radius

    def z_at(gamma_deg: float) -> float:
        rho2 = R * R + d * d - 2 * R * d * math.cos(math.radians(gamma_deg))
        return math.sqrt(rod * rod - rho2)

    hk.inverse(geometry, hk.Pose.from_rpy(0, 0, z_at(67.6)))
    with pytest.raises(hk.UnreachableError, match="carriage gap"):
        hk.inverse(geometry, hk.Pose.from_rpy(0, 0, z_at(67.4)))
    with pytest.raises(hk.UnreachableError, match="carriage order"):
        hk.inverse(geometry, hk.Pose.from_rpy(0, 0, z_at(59.0)))


def test_carriage_gap_and_order(geometry: hk.Geometry) -> None:
    # Shrinking the platform towards a vertex above the ring sends carriages together; find the
    # first pose along a line where the gap binds and check the reported gap.
    h = geometry.home_height
    seen = set()
    for x in np.linspace(0.0, 0.12, 241):
        try:
            hk.inverse(geometry, hk.Pose.from_rpy(float(x), 0.0, h - 0.02))
        except hk.UnreachableError as e:
            seen.add(e.constraint)
            if e.constraint == "carriage gap":
                assert "15.000 deg" in str(e)
                break
    assert "carriage gap" in seen
    # Angles out of cyclic order are rejected by check_angles.
    q = list(geometry.home_angles)
    q[0], q[1] = q[1], q[0]  # A1 and B1 swapped: they would have passed each other
    with pytest.raises(hk.UnreachableError, match="carriage order"):
        hk.check_angles(geometry, q)
    hk.check_angles(geometry, geometry.home_angles)


def test_gap_constraint_is_exactly_the_minimum(geometry: hk.Geometry) -> None:
    wide = hk.Geometry(min_carriage_gap=math.radians(50.0))
    P, Q = random_poses(geometry, 300, seed=5)
    q, ok = hk.inverse_batch(geometry, P, Q)
    qw, okw = hk.inverse_batch(wide, P, Q)
    # Independent gap computation on the default geometry's answers.
    ordered = np.sort(np.mod(q[ok], TAU), axis=1)
    gaps = np.diff(np.concatenate([ordered, ordered[:, :1] + TAU], axis=1), axis=1).min(axis=1)
    assert np.array_equal(okw[ok], gaps >= math.radians(50.0))
    assert gaps.min() >= math.radians(15.0)


def test_drive_limits(geometry: hk.Geometry) -> None:
    home = np.degrees(geometry.home_angles)
    limits = tuple((math.radians(h - 5), math.radians(h + 5)) for h in home)
    g = hk.Geometry(drive_limits=limits)
    hk.inverse(g, g.home_pose())
    with pytest.raises(hk.UnreachableError) as info:
        hk.inverse(g, hk.Pose.from_rpy(0, 0, g.home_height, yaw=math.radians(6)))
    assert info.value.constraint == "drive limits" and info.value.drive == "drive_a1"
    P = np.array([[0, 0, g.home_height]] * 2)
    Q = np.array([[0, 0, 0, 1], hk.quaternion_from_rpy(0, 0, math.radians(6))])
    assert hk.inverse_batch(g, P, Q)[1].tolist() == [True, False]


def test_joint_cone_limit(geometry: hk.Geometry) -> None:
    # Level at z = 0.2 m the rods lean acos(0.2 / 0.35) = 55.15 deg from the vertical (and from the
    # platform normal); the home pose leans 51.9 deg.
    pose = hk.Pose.from_rpy(0, 0, 0.2)
    hk.inverse(geometry, pose)  # default limit 80 deg
    tight = hk.Geometry(joint_cone_limit=math.radians(55.0))
    with pytest.raises(hk.UnreachableError) as info:
        hk.inverse(tight, pose)
    assert info.value.constraint == "joint cone" and "55.15" in str(info.value)
    hk.inverse(hk.Geometry(joint_cone_limit=math.radians(55.3)), pose)
    # A tilt makes the platform joints lean more than the carriage joints.
    tilted = hk.Pose.from_rpy(0, 0, 0.23, roll=math.radians(10))
    with pytest.raises(hk.UnreachableError, match="platform joint"):
        hk.inverse(tight, tilted)
    assert not hk.inverse_batch(tight, [pose.position], [pose.quaternion])[1][0]


@pytest.mark.parametrize(
    "bad",
    [
        ((math.nan, 0, 0.2), (0, 0, 0, 1)),
        ((0, math.inf, 0.2), (0, 0, 0, 1)),
        ((0, 0, 0.2), (0, 0, 0, 0)),
        ((0, 0, 0.2), (0, 0, math.nan, 1)),
        ((0, 0, 0.2), (0, 0, 0, 2)),
        ((0, 0), (0, 0, 0, 1)),
        ((0, 0, 0.2), (0, 0, 1)),
    ],
)
def test_malformed_poses_raise_value_error(bad: tuple) -> None:
    with pytest.raises(ValueError) as info:
        hk.Pose(*bad)
    assert str(info.value)


def test_inverse_rejects_non_pose(geometry: hk.Geometry) -> None:
    with pytest.raises(TypeError):
        hk.inverse(geometry, (0, 0, 0.2))  # type: ignore[arg-type]


def test_batch_equals_scalar(geometry: hk.Geometry) -> None:
    rng = np.random.default_rng(7)
    n = 3000
    P = np.column_stack(
        [rng.uniform(-0.06, 0.06, n), rng.uniform(-0.06, 0.06, n), rng.uniform(0.1, 0.3, n)]
    )
    P[:20, 2] = rng.uniform(-0.05, 0.0, 20)  # some below the base
    Q = rng.normal(size=(n, 4)) * [0.05, 0.05, 1.0, 1.0]
    Q /= np.linalg.norm(Q, axis=1, keepdims=True)
    q, ok = hk.inverse_batch(geometry, P, Q, chunk=512)
    assert 0.05 < ok.mean() < 0.95  # the sample must exercise both outcomes
    for k in range(n):
        try:
            s = hk.inverse(geometry, hk.Pose(tuple(P[k]), tuple(Q[k])))
        except hk.UnreachableError:
            assert not ok[k], k
            assert np.isnan(q[k]).all()
            continue
        assert ok[k], k
        assert np.abs(np.array(s) - q[k]).max() < 1e-12


def test_batch_marks_malformed_rows_invalid(geometry: hk.Geometry) -> None:
    h = geometry.home_height
    P = np.array([[0, 0, h], [np.nan, 0, h], [0, 0, h], [0, 0, h], [0, 0, np.inf]])
    Q = np.array([[0, 0, 0, 1], [0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 3], [0, 0, 0, 1]])
    q, ok = hk.inverse_batch(geometry, P, Q)
    assert ok.tolist() == [True, False, False, False, False]
    assert np.isnan(q[1:]).all()
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        hk.inverse_batch(geometry, np.zeros((3, 2)), np.zeros((3, 4)))
    with pytest.raises(ValueError, match="rows"):
        hk.inverse_batch(geometry, np.zeros((3, 3)), np.zeros((2, 4)))


def test_batch_never_writes_to_its_inputs(geometry: hk.Geometry) -> None:
    h = geometry.home_height
    for n in (1, 2, 5):
        P = np.tile([0.0, 0.0, h], (n, 1))
        Q = np.tile([0.0, 0.0, 0.0, 1.005], (n, 1))  # accepted, normalised internally
        P0, Q0 = P.copy(), Q.copy()
        q, ok = hk.inverse_batch(geometry, P, Q)
        assert ok.all()
        assert np.array_equal(P, P0) and np.array_equal(Q, Q0)
    ro = np.broadcast_to(np.array([[0.0, 0.0, 0.0, 1.0]]), (3, 4))  # read-only view
    assert hk.inverse_batch(geometry, np.tile([0.0, 0.0, h], (3, 1)), ro)[1].all()


def test_batch_equals_per_pose_with_references(geometry: hk.Geometry) -> None:
    """Issue 15: batch rows equal inverse() on the same pose and reference (bit for bit with the
    compiled path, which shares one C routine); unreachable rows are invalid and NaN."""
    import importlib

    compiled = importlib.import_module("hexa_kinematics.inverse").COMPILED
    rng = np.random.default_rng(15)
    n = 4000
    P = np.column_stack(
        [rng.uniform(-0.07, 0.07, n), rng.uniform(-0.07, 0.07, n), rng.uniform(0.1, 0.3, n)]
    )
    Q = rng.normal(size=(n, 4)) * [0.06, 0.06, 1.0, 1.0]
    Q /= np.linalg.norm(Q, axis=1, keepdims=True)
    refs = np.array(geometry.home_angles) + rng.uniform(-20.0, 20.0, (n, 6))
    for ref in (None, refs):
        q, ok = hk.inverse_batch(geometry, P, Q, ref)
        assert 0.05 < ok.mean() < 0.95
        for k in range(n):
            r = None if ref is None else tuple(ref[k])
            try:
                s = np.array(hk.inverse(geometry, hk.Pose(tuple(P[k]), tuple(Q[k])), r))
            except hk.UnreachableError:
                assert not ok[k] and np.isnan(q[k]).all(), k
                continue
            assert ok[k], k
            if compiled:
                assert np.array_equal(s, q[k]), k
            else:
                assert np.abs(s - q[k]).max() < 1e-12, k


def test_batch_rejects_a_bad_norm_whatever_the_reference(geometry: hk.Geometry) -> None:
    """A quaternion norm beyond 1e-2 from 1 is invalid, also for rows whose reference makes
    their angles two turns apart (those take the scalar path in the C batch)."""
    h = geometry.home_height
    n = 200
    P = np.tile([0.0, 0.0, h], (n, 1))
    Q = np.tile([0.0, 0.0, 0.0, 1.5], (n, 1))
    Q[::2] = [0.0, 0.0, 0.0, 1e-300]
    refs = np.array(geometry.home_angles) + np.linspace(-20.0, 20.0, n * 6).reshape(n, 6)
    for ref in (None, refs):
        q, ok = hk.inverse_batch(geometry, P, Q, ref)
        assert not ok.any() and np.isnan(q).all()
    good = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    assert hk.inverse_batch(geometry, P, good, refs)[1].all()  # the same rows, a unit norm
