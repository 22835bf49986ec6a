"""The inverse dynamics against MuJoCo, the independent rigid-body engine (docs/dynamics.md):
the closed chain built from the generated MJCF with connect equalities (mujoco_reference.py).
Goal of the issue: agreement to 1e-6 relative on gravity torques and full inverse dynamics."""

from __future__ import annotations

import numpy as np
import pytest
from mujoco_reference import MujocoReference
from scipy.spatial.transform import Rotation

from hexa_kinematics import Geometry, Pose, UnreachableError
from hexa_kinematics.dynamics import (
    DynamicsModel,
    Inertia,
    Payload,
    gravity_torques,
    inverse_dynamics,
    inverse_dynamics_batch,
)

TOLERANCE = 1e-8  # relative to the largest torque; measured: ~3e-11 (docs/dynamics.md)

MODELS = {
    "default, no payload": DynamicsModel.default(),
    "3 kg payload off-centre": DynamicsModel.default().with_payload(
        Payload(3.0, (0.01, -0.02, 0.05), (0.010, 0.012, 0.008, 0.001, 0.0, -0.0005))
    ),
    "point payload, tilted gravity, heavy rods": DynamicsModel(
        Geometry(ring_radius=0.3, rod_length=0.4, platform_side=0.25),
        Inertia.from_mapping(
            {
                **Inertia.default().to_mapping(),
                "gravity": [0.8, -0.5, -9.7],
                "rod": {"mass": 0.3, "com": 0.12, "inertia": 0.002},
                "carriage": {"mass": 1.2},
            }
        ),
    ).with_payload(Payload.point(5.0, (0.0, 0.03, 0.08))),
}


def states(model: DynamicsModel, n: int, seed: int) -> list[tuple[Pose, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    h = model.geometry.home_height
    out = []
    while len(out) < n:
        p = np.array([*rng.uniform(-0.04, 0.04, 2), h + rng.uniform(-0.05, 0.04)])
        eul = [*rng.uniform(-0.25, 0.25, 2), rng.uniform(-3.5, 3.5)]
        pose = Pose(p, tuple(Rotation.from_euler("xyz", eul).as_quat()))
        tw = rng.normal(0.0, [0.3, 0.3, 0.3, 2.0, 2.0, 2.0])
        ac = rng.normal(0.0, [3.0, 3.0, 3.0, 20.0, 20.0, 20.0])
        try:
            inverse_dynamics(model, pose)
        except UnreachableError:
            continue
        out.append((pose, tw, ac))
    return out


@pytest.fixture(scope="module", params=list(MODELS))
def case(request):  # type: ignore[no-untyped-def]
    model = MODELS[request.param]
    return model, MujocoReference(model)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


def test_the_generated_model_closes_the_chain(case) -> None:  # type: ignore[no-untyped-def]
    model, ref = case
    assert ref.m.neq == 6 and ref.m.nv == 6 + 6 + 18
    for pose, _, _ in states(model, 20, seed=1):
        assert ref.set_pose(pose) < 1e-12  # MuJoCo's own loop residual at the IK's carriages
    total = model.mass + 6 * (model.inertia.carriage_mass + model.inertia.rod.mass)
    assert float(ref.m.body_subtreemass[0]) == pytest.approx(total, rel=1e-9)


def test_gravity_torques_agree_with_mujoco(case) -> None:  # type: ignore[no-untyped-def]
    model, ref = case
    worst = 0.0
    for pose, _, _ in states(model, 60, seed=2):
        got = np.array(gravity_torques(model, pose))
        want, checks = ref.inverse_dynamics(pose)
        assert checks["fit"] < 1e-9 * np.abs(want).max()
        worst = max(worst, _rel(got, want))
    assert worst < TOLERANCE


def test_full_inverse_dynamics_agrees_with_mujoco(case) -> None:  # type: ignore[no-untyped-def]
    model, ref = case
    worst = 0.0
    sample = states(model, 80, seed=3)
    for pose, tw, ac in sample:
        got = np.array(inverse_dynamics(model, pose, tw, ac))
        want, checks = ref.inverse_dynamics(pose, tw, ac)
        assert checks["velocity"] < 1e-12 and checks["fit"] < 1e-8 * np.abs(want).max()
        worst = max(worst, _rel(got, want))
    assert worst < TOLERANCE
    # the batch path on the same states
    P = np.array([s[0].position for s in sample])
    Q = np.array([s[0].quaternion for s in sample])
    tau, ok = inverse_dynamics_batch(model, P, Q, [s[1] for s in sample], [s[2] for s in sample])
    assert ok.all()
    for row, (pose, tw, ac) in zip(tau, sample[:10], strict=False):
        assert _rel(row, ref.inverse_dynamics(pose, tw, ac)[0]) < TOLERANCE


def test_velocity_terms_alone_agree_with_mujoco(case) -> None:  # type: ignore[no-untyped-def]
    """Coriolis and centrifugal terms, gravity off: no acceleration, only a twist."""
    model, _ = case
    no_g = DynamicsModel(
        model.geometry,
        Inertia.from_mapping({**model.inertia.to_mapping(), "gravity": [0.0, 0.0, 0.0]}),
    )
    ref = MujocoReference(no_g)
    for pose, tw, _ in states(no_g, 20, seed=4):
        got = np.array(inverse_dynamics(no_g, pose, tw, None))
        want, _ = ref.inverse_dynamics(pose, tw)
        assert np.abs(want).max() > 1e-4  # the terms are there to compare
        assert _rel(got, want) < TOLERANCE
