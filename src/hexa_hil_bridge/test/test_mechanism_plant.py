"""The mechanism in the C plant (firmware_c/hexa_mechanism.c): a closed chain that stays closed,
keeps its energy when nothing dissipates, falls as MuJoCo says it falls, holds on its brakes and
sags when a drive is lost (docs/dynamics.md, "The plant")."""

from __future__ import annotations

import ctypes
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hexa_hil_bridge import c_build
from hexa_hil_bridge.mechanism_config import SINGULAR_PIVOT
from hexa_hil_bridge.target_config import TargetConfig
from hexa_kinematics import Pose, inverse
from hexa_kinematics.dynamics import DynamicsModel, Inertia, Payload

D6 = ctypes.c_double * 6


class _Model(ctypes.Structure):
    _fields_ = [
        ("ring_radius", ctypes.c_double), ("rod_length", ctypes.c_double),
        ("vertices", ctypes.c_double * 6), ("gravity", ctypes.c_double * 3),
        ("mass", ctypes.c_double), ("com", ctypes.c_double * 3),
        ("inertia", ctypes.c_double * 9), ("rod_mass", ctypes.c_double * 3),
        ("rod_weight", ctypes.c_double * 2), ("drive_inertia", ctypes.c_double),
        ("carriage_mass", ctypes.c_double), ("singular_pivot", ctypes.c_double),
    ]  # fmt: skip


class _Mech(ctypes.Structure):
    _fields_ = [
        ("p", ctypes.c_double * 3), ("quat", ctypes.c_double * 4), ("xi", D6), ("q", D6),
        ("v", D6), ("limit_hits", ctypes.c_long),
    ]  # fmt: skip


@pytest.fixture(scope="module")
def lib(tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    """hexa_mechanism.c and hexa_dynamics.c as a library of their own (the plant's core)."""
    out = tmp_path_factory.mktemp("mech") / "libmech.so"
    src, dyn = c_build.source_dir(), c_build.dynamics_dir()
    cmd = ["gcc", *c_build.CFLAGS, "-shared", "-I", str(src), "-I", str(dyn), "-o", str(out),
           str(src / "hexa_mechanism.c"), str(dyn / "hexa_dynamics.c"), "-lm"]  # fmt: skip
    built = subprocess.run(cmd, capture_output=True, text=True)
    assert built.returncode == 0, built.stderr
    so = ctypes.CDLL(str(out))
    so.hexa_mech_init.argtypes = [ctypes.POINTER(_Mech), ctypes.POINTER(_Model), D6]
    so.hexa_mech_step.argtypes = [ctypes.POINTER(_Mech), ctypes.POINTER(_Model), ctypes.c_double,
                                  D6, ctypes.c_double, D6]  # fmt: skip
    so.hexa_mech_energy.argtypes = [ctypes.POINTER(_Mech), ctypes.POINTER(_Model),
                                    ctypes.POINTER(ctypes.c_double),
                                    ctypes.POINTER(ctypes.c_double)]  # fmt: skip
    return so


def c_model(model: DynamicsModel) -> _Model:
    m = _Model()
    for name, values in model.c_fields(SINGULAR_PIVOT).items():
        if len(values) == 1:
            setattr(m, name, values[0])
        else:
            getattr(m, name)[:] = values
    return m


def no_gravity(model: DynamicsModel) -> DynamicsModel:
    data = {**model.inertia.to_mapping(), "gravity": [0.0, 0.0, 0.0]}
    return DynamicsModel(model.geometry, Inertia.from_mapping(data))


MODEL = DynamicsModel.default().with_payload(
    Payload(2.0, (0.01, -0.005, 0.04), (0.004, 0.005, 0.003, 0.0002, 0.0, 0.0))
)


def start(lib: ctypes.CDLL, model: DynamicsModel, q0: tuple[float, ...] | None = None) -> _Mech:
    s = _Mech()
    q = q0 if q0 is not None else model.geometry.home_angles
    assert lib.hexa_mech_init(ctypes.byref(s), ctypes.byref(c_model(model)), D6(*q)) == 0
    return s


def energy(lib: ctypes.CDLL, s: _Mech, m: _Model) -> float:
    t, v = ctypes.c_double(), ctypes.c_double()
    lib.hexa_mech_energy(ctypes.byref(s), ctypes.byref(m), ctypes.byref(t), ctypes.byref(v))
    return t.value + v.value


def test_init_is_the_forward_kinematics(lib: ctypes.CDLL) -> None:
    g = MODEL.geometry
    pose = Pose.from_rpy(0.01, -0.02, 0.2, 0.1, -0.05, 1.0)
    q0 = inverse(g, pose)
    s = start(lib, MODEL, q0)
    assert np.allclose(list(s.p), pose.position, atol=1e-12)
    assert abs(abs(np.dot(list(s.quat), pose.quaternion)) - 1.0) < 1e-12
    assert np.allclose(list(s.q), q0, atol=1e-13)


def loop_error(model: DynamicsModel, s: _Mech) -> float:
    """The largest |C - A| - l over the six rods [m]: the chain's closure."""
    g = model.geometry
    rot = np.asarray(Pose(tuple(s.p), tuple(s.quat)).rotation_matrix())
    worst = 0.0
    for k in range(6):
        c = np.asarray(s.p) + rot @ np.array([*g.vertices_local[k // 2], 0.0])
        a = g.ring_radius * np.array([math.cos(s.q[k]), math.sin(s.q[k]), 0.0])
        worst = max(worst, abs(float(np.linalg.norm(c - a)) - g.rod_length))
    return worst


def test_spinning_without_gravity_keeps_its_energy(lib: ctypes.CDLL) -> None:
    """Free motion (no torque, no friction, no gravity): a spin with a wobble, 4 s (then it has
    drifted to the edge of the workspace: nothing holds a free mechanism)."""
    centred = Payload(2.0, (0.0, 0.0, 0.04), (4e-3, 4e-3, 3e-3, 0.0, 0.0, 0.0))
    model = no_gravity(DynamicsModel.default().with_payload(centred))
    m = c_model(model)
    s = start(lib, model)
    s.xi[:] = (0.0, 0.0, 0.0, 0.05, -0.03, 2.0)
    e0 = energy(lib, s, m)
    zero = D6()
    worst = 0.0
    for n in range(4000):
        assert lib.hexa_mech_step(ctypes.byref(s), ctypes.byref(m), 1e-3, zero, 0.0, zero) == 0
        if n % 100 == 99:
            worst = max(worst, abs(energy(lib, s, m) - e0))
    assert abs(s.q[0] - model.geometry.home_angles[0]) > 5.0  # it really turned
    assert worst / e0 / 4.0 <= 1e-6  # drift per second, of the stored (kinetic) energy


def test_a_60_s_controlled_run_keeps_the_chain_closed(lib: ctypes.CDLL) -> None:
    """60 s of motion under a PD law with dry and viscous friction: the loop closure."""
    m = c_model(MODEL)
    s = start(lib, MODEL)
    home = np.asarray(MODEL.geometry.home_angles)
    dry = D6(*([0.06] * 6))
    worst = 0.0
    h = 1e-3
    for n in range(60_000):
        t = n * h
        target = home + 0.3 * math.sin(0.7 * t) + 0.02 * np.sin(2.0 * t + np.arange(6))
        tau = 40.0 * (target - np.asarray(s.q)) - 2.0 * np.asarray(s.v)
        assert lib.hexa_mech_step(ctypes.byref(s), ctypes.byref(m), h, D6(*tau), 0.05, dry) == 0
        if n % 500 == 0:
            worst = max(worst, loop_error(MODEL, s))
    assert s.limit_hits == 0
    assert worst <= 1e-9


def test_falling_under_gravity_keeps_energy(lib: ctypes.CDLL) -> None:
    m = c_model(MODEL)
    s = start(lib, MODEL)
    e0 = energy(lib, s, m)
    zero = D6()
    for _ in range(250):  # 0.25 s: the platform falls some 6 cm, carriages swing apart
        assert lib.hexa_mech_step(ctypes.byref(s), ctypes.byref(m), 1e-3, zero, 0.0, zero) == 0
    t, v = ctypes.c_double(), ctypes.c_double()
    lib.hexa_mech_energy(ctypes.byref(s), ctypes.byref(m), ctypes.byref(t), ctypes.byref(v))
    assert s.p[2] < MODEL.geometry.home_height - 0.03
    assert t.value > 1.0  # joules converted
    assert abs(t.value + v.value - e0) <= 1e-6 * t.value * 0.25


def test_free_motion_matches_mujoco(lib: ctypes.CDLL) -> None:
    """1 s under gravity with viscous drives, no torque: the drive angles against a reference
    integrated (DOP853) from MuJoCo's dynamics of the same model."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "hexa_kinematics" / "test"))
    from mujoco_reference import MujocoReference

    model = DynamicsModel.default().with_payload(Payload.point(1.0, (0.0, 0.01, 0.03)))
    b = 1.0  # N·m·s/rad
    ref = MujocoReference(model)
    g = model.geometry

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        quat = y[3:7] / np.linalg.norm(y[3:7])
        pose = Pose(tuple(y[:3]), tuple(quat))
        xi = y[7:]
        tau0, _ = ref.inverse_dynamics(pose, xi, np.zeros(6))
        A = np.empty((6, 6))
        g0, _ = ref.inverse_dynamics(pose)
        for j in range(6):
            e = np.zeros(6)
            e[j] = 1.0
            A[:, j] = ref.inverse_dynamics(pose, np.zeros(6), e)[0] - g0
        qd = ref.drive_rates(pose, xi)
        acc = np.linalg.solve(A, -b * qd - tau0)
        w = xi[3:]
        x, yq, z, qw = quat
        dq = 0.5 * np.array([qw * w[0] + w[1] * z - w[2] * yq, qw * w[1] + w[2] * x - w[0] * z,
                             qw * w[2] + w[0] * yq - w[1] * x, -(w @ quat[:3])])  # fmt: skip
        return np.concatenate((xi[:3], dq, acc))

    home = g.home_pose()
    y0 = np.concatenate((home.position, home.quaternion, np.zeros(6)))
    sol = solve_ivp(rhs, (0.0, 1.0), y0, method="DOP853", rtol=1e-10, atol=1e-12)
    assert sol.success
    yf = sol.y[:, -1]
    q_ref = inverse(g, Pose(tuple(yf[:3]), tuple(yf[3:7] / np.linalg.norm(yf[3:7]))))

    m = c_model(model)
    s = start(lib, model)
    zero = D6()
    for _ in range(1000):
        assert lib.hexa_mech_step(ctypes.byref(s), ctypes.byref(m), 1e-3, zero, b, zero) == 0
    moved = max(abs(a - c) for a, c in zip(s.q, g.home_angles, strict=True))
    assert moved > 0.02  # it sagged: the comparison is of a real motion
    assert max(abs(a - c) for a, c in zip(s.q, q_ref, strict=True)) <= 1e-6


def test_dry_friction_holds_and_releases(lib: ctypes.CDLL) -> None:
    m = c_model(MODEL)
    s = start(lib, MODEL)
    zero = D6()
    held = D6(*([5.0] * 6))  # a brake: far more than the gravity torques (~0.6 N·m)
    assert lib.hexa_mech_step(ctypes.byref(s), ctypes.byref(m), 1e-3, zero, 0.0, held) == 0
    q0 = list(s.q)  # (the first step gives q from the pose: init's q0 to the last ulp)
    assert np.allclose(q0, MODEL.geometry.home_angles, atol=1e-14)
    for _ in range(500):
        assert lib.hexa_mech_step(ctypes.byref(s), ctypes.byref(m), 1e-3, zero, 0.0, held) == 0
    assert list(s.q) == q0 and list(s.v) == [0.0] * 6  # exactly still
    weak = D6(*([0.05] * 6))  # less than gravity needs: it slides
    for _ in range(100):
        assert lib.hexa_mech_step(ctypes.byref(s), ctypes.byref(m), 1e-3, zero, 0.0, weak) == 0
    assert s.p[2] < MODEL.geometry.home_height - 1e-4


def test_target_config_carries_the_mechanism_to_the_c_plant() -> None:
    cfg = TargetConfig.from_mapping({"mechanism": {"enabled": True, "payload_mass": 2.0}})
    items = dict(cfg.mechanism.c_items())
    assert items["mechanism.enabled"] == "true"
    assert float(items["mechanism.mass"]) == pytest.approx(MODEL.inertia.platform.mass + 2.0)
    assert len(items["mechanism.inertia"].split(",")) == 9
    with pytest.raises(ValueError, match="payload_mass"):
        TargetConfig.from_mapping({"mechanism": {"enabled": True, "payload_mass": -1}})
    with pytest.raises(ValueError, match="unknown keys"):
        TargetConfig.from_mapping({"mechanism": {"enable": True}})


def test_the_plant_and_the_inertia_file_must_describe_the_same_drive() -> None:
    with pytest.raises(ValueError, match="plant.gear_ratio = 25.0 but the mechanism's inertia"):
        TargetConfig.from_mapping({"plant": {"gear_ratio": 25.0}, "mechanism": {"enabled": True}})
    # without the mechanism the plant's drive stands alone
    assert TargetConfig.from_mapping({"plant": {"gear_ratio": 25.0}}).plant.gear_ratio == 25.0
