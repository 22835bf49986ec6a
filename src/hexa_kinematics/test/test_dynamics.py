"""The inertial model and the inverse dynamics, without an engine: YAML rules, the compiled path
against the reference, scalar against batch, and the power balance τ·q' = d(T + V)/dt along
motions (a second derivation: the energy of every body, differentiated numerically)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hexa_kinematics import Pose, UnreachableError, inverse, jacobian
from hexa_kinematics.dynamics import (
    DynamicsModel,
    Inertia,
    Payload,
    compiled,
    default_inertia_path,
    drive_motion,
    gravity_torques,
    inverse_dynamics,
    inverse_dynamics_batch,
    inverse_dynamics_py,
    platform_motion,
)
from hexa_kinematics.dynamics import virtual_work as idm
from hexa_kinematics.errors import InertiaError

PAYLOAD = Payload(3.0, (0.01, -0.02, 0.05), (0.010, 0.012, 0.008, 0.001, 0.0, -0.0005))


@pytest.fixture(scope="module")
def model() -> DynamicsModel:
    return DynamicsModel.default().with_payload(PAYLOAD)


def random_states(n: int, seed: int = 0) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    P = np.column_stack(
        [rng.uniform(-0.04, 0.04, n), rng.uniform(-0.04, 0.04, n), rng.uniform(0.17, 0.26, n)]
    )
    eul = np.column_stack([rng.uniform(-0.3, 0.3, (n, 2)), rng.uniform(-4, 4, n)])
    Q = Rotation.from_euler("xyz", eul).as_quat()
    T = rng.normal(0.0, [0.2, 0.2, 0.2, 1.5, 1.5, 1.5], (n, 6))
    A = rng.normal(0.0, [2.0, 2.0, 2.0, 15.0, 15.0, 15.0], (n, 6))
    return P, Q, T, A


# ---------------------------------------------------------------------------- the YAML
def test_default_yaml_loads_and_round_trips() -> None:
    ine = Inertia.from_yaml(default_inertia_path())
    assert ine.platform.mass > 0 and ine.payload.mass == 0.0
    assert Inertia.from_mapping(ine.to_mapping()) == ine
    assert ine.drive.reflected_inertia == pytest.approx(20.0**2 * 1.2e-5)


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (lambda d: d.update(extra=1), "extra"),
        (lambda d: d["rod"].pop("com"), "rod.com"),
        (lambda d: d["platform"].update(mass=-1.0), "platform.mass"),
        (lambda d: d["payload"].update(inertia=[1, 1, 3, 0, 0, 0]), "payload.inertia"),
        (lambda d: d["payload"].update(inertia=[-1, 1, 1, 0, 0, 0]), "payload.inertia"),
        (lambda d: d["payload"].update(com=[0, 0]), "payload.com"),
        (lambda d: d["drive"].update(torque_limit_peak=1.0), "drive.torque_limit_peak"),
        (lambda d: d["drive"].update(gear_ratio=0), "drive.gear_ratio"),
        (lambda d: d.update(gravity=[0, 0, float("nan")]), "gravity"),
        (lambda d: d["carriage"].update(mass="heavy"), "carriage.mass"),
        (lambda d: d["drive"].update(torque_constant=True), "drive.torque_constant"),
    ],
)
def test_bad_yaml_is_an_error_naming_the_key(edit, key) -> None:  # type: ignore[no-untyped-def]
    data = Inertia.default().to_mapping()
    edit(data)
    with pytest.raises(InertiaError) as exc:
        Inertia.from_mapping(data, source="x.yaml")
    assert exc.value.key == key
    assert "x.yaml" in str(exc.value)


def test_rod_com_outside_the_rod_is_rejected() -> None:
    data = Inertia.default().to_mapping()
    data["rod"]["com"] = 0.5
    with pytest.raises(InertiaError, match="rod.com"):
        DynamicsModel.default().__class__(DynamicsModel.default().geometry,
                                          Inertia.from_mapping(data))


def test_payload_is_joined_to_the_platform_by_the_parallel_axis_theorem() -> None:
    base = DynamicsModel.default()
    m = base.with_payload(Payload.point(2.0, (0.1, 0.0, 0.0)))
    pm = base.inertia.platform.mass
    assert m.mass == pytest.approx(pm + 2.0)
    cx = 2.0 * 0.1 / (pm + 2.0)
    assert m.com[0] == pytest.approx(cx)
    cz = pm * 0.004 / (pm + 2.0)
    # About the joint centre of mass: the platform's own + pm d² + 2 d'² (parallel axes).
    izz = base.inertia.platform.inertia[2] + pm * (cx**2) + 2.0 * (0.1 - cx) ** 2
    ixx = base.inertia.platform.inertia[0] + pm * (0.004 - cz) ** 2 + 2.0 * cz**2
    assert m.inertia_com[2][2] == pytest.approx(izz)
    assert m.inertia_com[0][0] == pytest.approx(ixx)
    assert m.inertia_com[0][2] == pytest.approx(-(pm * (0 - cx) * (0.004 - cz)
                                                  + 2.0 * (0.1 - cx) * (0 - cz)))


# ---------------------------------------------------------------------------- paths agree
def test_compiled_scalar_matches_the_reference(model: DynamicsModel) -> None:
    if not compiled.COMPILED:
        pytest.skip("compiled inverse dynamics not built (HEXA_REQUIRE_COMPILED makes it fail)")
    P, Q, T, A = random_states(300)
    checked = 0
    for p, q, t, a in zip(P, Q, T, A, strict=True):
        pose = Pose(p, q)
        try:
            ref = inverse_dynamics_py(model, pose, t, a)
        except UnreachableError:
            continue
        got = inverse_dynamics(model, pose, t, a)
        assert np.allclose(got, ref, rtol=1e-12, atol=1e-12 * max(map(abs, ref)))
        checked += 1
    assert checked > 100


@pytest.mark.parametrize("pure", [False, True])
def test_batch_matches_scalar_and_marks_bad_rows(model: DynamicsModel, monkeypatch, pure) -> None:  # type: ignore[no-untyped-def]
    if pure:
        monkeypatch.setattr(compiled, "COMPILED", False)
    P, Q, T, A = random_states(2000, seed=3)
    P[5] = (0.0, 0.0, 0.5)  # unreachable
    T[7, 2] = np.nan  # malformed
    Q[9] = (0.0, 0.0, 0.0, 0.0)  # not a rotation
    tau, ok = inverse_dynamics_batch(model, P, Q, T, A)
    assert not ok[5] and not ok[7] and not ok[9]
    assert np.isnan(tau[~ok]).all() and np.isfinite(tau[ok]).all()
    assert 0.3 < ok.mean() < 1.0
    for i in np.flatnonzero(ok)[::23]:
        ref = inverse_dynamics_py(model, Pose(P[i], Q[i]), T[i], A[i])
        assert np.allclose(tau[i], ref, rtol=1e-11, atol=1e-11 * np.abs(ref).max())
    for i in np.flatnonzero(~ok)[:20]:
        with pytest.raises(ValueError):
            inverse_dynamics_py(model, Pose(P[i], Q[i]), T[i], A[i])


def test_bad_input_says_what_is_wrong(model: DynamicsModel) -> None:
    home = model.geometry.home_pose()
    with pytest.raises(ValueError, match="twist must be 6 numbers"):
        inverse_dynamics(model, home, (0.0, 0.0))
    with pytest.raises(ValueError, match="accel must be finite"):
        inverse_dynamics(model, home, None, (0, 0, math.inf, 0, 0, 0))
    with pytest.raises(UnreachableError, match="height"):
        inverse_dynamics(model, Pose((0.0, 0.0, 0.6), (0.0, 0.0, 0.0, 1.0)))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        inverse_dynamics_batch(model, np.zeros((3, 2)), np.zeros((3, 4)))
    with pytest.raises(ValueError, match=r"twists must have shape \(2, 6\)"):
        inverse_dynamics_batch(model, np.zeros((2, 3)), np.zeros((2, 4)), np.zeros((3, 6)))


def test_dependent_rod_lines_are_a_singularity() -> None:
    a = [[1.0, 2.0, 3.0, 0.0, 0.0, 0.0]] * 2 + [[0.0] * i + [1.0] + [0.0] * (5 - i)
                                                for i in range(2, 6)]
    with pytest.raises(UnreachableError, match="singularity"):
        idm._solve6([row[:] for row in a], [1.0] * 6)
    good = [[4.0 if i == j else 1.0 for j in range(6)] for i in range(6)]
    x = idm._solve6([row[:] for row in good], [1.0, 2, 3, 4, 5, 6])
    assert np.allclose(np.array(good) @ x, [1, 2, 3, 4, 5, 6])


# ---------------------------------------------------------------------------- physics
def test_drive_motion_is_the_jacobian_and_its_derivative(model: DynamicsModel) -> None:
    g = model.geometry
    pose = Pose.from_rpy(0.01, -0.02, 0.22, 0.05, -0.04, 0.3)
    xi = np.array([0.02, -0.01, 0.015, 0.3, -0.2, 0.5])
    xid = np.array([0.4, 0.1, -0.3, 2.0, 1.0, -3.0])
    q, qd, qdd = drive_motion(model, pose, xi, xid)
    assert np.allclose(qd, jacobian(g, pose) @ xi, rtol=1e-12)

    def q_at(t: float) -> np.ndarray:  # the pose moved along (xi, xid) to second order
        p = np.asarray(pose.position) + xi[:3] * t + 0.5 * xid[:3] * t * t
        w_lin = xi[3:] * t + 0.5 * xid[3:] * t * t
        # exp(ω t + α t²/2) turns at ω + α t to first order (the ½ φ x φ' term is O(t²))
        rot = Rotation.from_rotvec(w_lin) * Rotation.from_quat(pose.quaternion)
        return np.array(inverse(g, Pose(p, tuple(rot.as_quat()))))

    h = 1e-4
    fd = (q_at(h) - 2 * q_at(0.0) + q_at(-h)) / (h * h)
    assert np.allclose(fd, qdd, rtol=1e-5, atol=1e-5)
    # and back: the platform motion of the drive-space point
    pose2, xi2, xid2 = platform_motion(model, q, qd, qdd, seed=pose)
    assert np.allclose(pose2.position, pose.position, atol=1e-10)
    assert np.allclose(xi2, xi, rtol=1e-9, atol=1e-12)
    assert np.allclose(xid2, xid, rtol=1e-8, atol=1e-10)


def _energy(model: DynamicsModel, pose: Pose, xi: np.ndarray) -> tuple[float, float]:
    """Kinetic and potential energy of every body, written out from the body velocities."""
    g, ine = model.geometry, model.inertia
    q, qd, _ = drive_motion(model, pose, xi)
    rot = np.asarray(pose.rotation_matrix())
    p = np.asarray(pose.position)
    v, w = xi[:3], xi[3:]
    grav = np.asarray(ine.gravity)
    kin = pot = 0.0
    for body in (ine.platform, ine.payload):
        if body.mass == 0.0:
            continue
        r = rot @ np.asarray(body.com)
        vg = v + np.cross(w, r)
        ixx, iyy, izz, ixy, ixz, iyz = body.inertia
        inertia = rot @ np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]) @ rot.T
        kin += 0.5 * body.mass * vg @ vg + 0.5 * w @ inertia @ w
        pot -= body.mass * grav @ (p + r)
    rod = ine.rod
    for k in range(6):
        lx, ly = g.vertices_local[k // 2]
        arm = rot @ np.array([lx, ly, 0.0])
        c, vc = p + arm, v + np.cross(w, arm)
        a = g.ring_radius * np.array([math.cos(q[k]), math.sin(q[k]), 0.0])
        va = g.ring_radius * qd[k] * np.array([-math.sin(q[k]), math.cos(q[k]), 0.0])
        # the rod: its centre of mass and its tumbling (|ω| = |u'| / l; no spin)
        sc = rod.com / g.rod_length
        vcom = (1 - sc) * va + sc * vc
        omega_sq = np.sum((vc - va) ** 2) / g.rod_length**2
        kin += 0.5 * rod.mass * vcom @ vcom + 0.5 * rod.inertia * omega_sq
        pot -= rod.mass * grav @ ((1 - sc) * a + sc * c)
        kin += 0.5 * (ine.carriage_mass * g.ring_radius**2 + ine.drive.reflected_inertia) * qd[
            k
        ] ** 2
        pot -= ine.carriage_mass * grav @ a
    return kin, pot


@pytest.mark.parametrize("seed", range(8))
def test_power_balance_along_motions(model: DynamicsModel, seed: int) -> None:
    rng = np.random.default_rng(11 + seed)
    x0 = np.array([*rng.uniform(-0.02, 0.02, 2), rng.uniform(0.2, 0.23)])
    ang0 = rng.uniform(-0.15, 0.15, 3)
    amp = rng.normal(0.0, [0.01, 0.01, 0.01, 0.1, 0.1, 0.3])
    om = rng.uniform(2.0, 6.0, 6)

    def state(t: float) -> tuple[Pose, np.ndarray, np.ndarray]:
        # position and a rotation about a fixed-in-time axis set: twist by differentiation
        x = x0 + amp[:3] * np.sin(om[:3] * t)
        v = amp[:3] * om[:3] * np.cos(om[:3] * t)
        a = -amp[:3] * om[:3] ** 2 * np.sin(om[:3] * t)
        rv = ang0 + amp[3:] * np.sin(om[3:] * t)
        return Pose(x, tuple(Rotation.from_rotvec(rv).as_quat())), v, a

    def twist_accel(t: float, h: float = 1e-5) -> tuple[Pose, np.ndarray, np.ndarray]:
        # ω from the rotation's derivative, α by differentiating ω: numerically
        pose, v, a = state(t)

        def omega(s: float) -> np.ndarray:
            r1 = Rotation.from_quat(state(s + h)[0].quaternion)
            r0 = Rotation.from_quat(state(s - h)[0].quaternion)
            return (r1 * r0.inv()).as_rotvec() / (2 * h)

        w = omega(t)
        al = (omega(t + 1e-4) - omega(t - 1e-4)) / 2e-4
        return pose, np.concatenate((v, w)), np.concatenate((a, al))

    t, h = 0.3, 1e-4
    pose, xi, xid = twist_accel(t)
    tau = np.array(inverse_dynamics(model, pose, xi, xid))
    _, qd, _ = drive_motion(model, pose, xi)
    power = tau @ np.asarray(qd)
    e1 = sum(_energy(model, *twist_accel(t + h)[:2]))
    e0 = sum(_energy(model, *twist_accel(t - h)[:2]))
    de = (e1 - e0) / (2 * h)
    assert power == pytest.approx(de, rel=2e-4, abs=1e-6)


def test_gravity_torques_hold_the_weight_of_a_payload(model: DynamicsModel) -> None:
    """Static: the work of the torques through any small drive motion equals the rise in
    potential energy (a finite-difference check in drive space)."""
    g = model.geometry
    pose = Pose.from_rpy(0.01, 0.02, 0.21, 0.1, -0.05, 0.7)
    tau = np.array(gravity_torques(model, pose))
    J = jacobian(g, pose)
    rng = np.random.default_rng(2)
    for _ in range(5):
        dq = rng.normal(0.0, 1e-6, 6)
        dxi = np.linalg.solve(J, dq)
        _, v0 = _energy(model, pose, np.zeros(6))
        p2 = Pose(np.asarray(pose.position) + dxi[:3],
                  tuple((Rotation.from_rotvec(dxi[3:]) * Rotation.from_quat(pose.quaternion))
                        .as_quat()))
        _, v1 = _energy(model, p2, np.zeros(6))
        assert tau @ dq == pytest.approx(v1 - v0, rel=1e-4, abs=1e-12)


def test_cli_prints_torques_as_json(capsys, tmp_path) -> None:  # type: ignore[no-untyped-def]
    import json

    from hexa_kinematics.dynamics.__main__ import main

    xml = tmp_path / "hexa.xml"
    assert main(["--pose", "0", "0", "0.216", "--payload-kg", "3", "--payload-com", "0", "0",
                 "0.05", "--accel", "0", "0", "2", "0", "0", "0", "--mjcf", str(xml)]) == 0
    out = json.loads(capsys.readouterr().out)
    model = DynamicsModel.default().with_payload(Payload.point(3.0, (0.0, 0.0, 0.05)))
    want = inverse_dynamics(model, model.geometry.home_pose().__class__(
        (0.0, 0.0, 0.216), (0.0, 0.0, 0.0, 1.0)), None, (0, 0, 2.0, 0, 0, 0))
    assert list(out["torque_nm"].values()) == pytest.approx(want)
    assert out["limits_nm"] == {"continuous": 4.0, "peak": 10.0}
    assert "<connect" in xml.read_text()
    assert main(["--pose", "0", "0", "0.6"]) == 2
    assert "height" in capsys.readouterr().err
    assert main(["--pose", "0", "0", "0.216", "--payload-kg", "-1"]) == 2
    assert "payload.mass" in capsys.readouterr().err
