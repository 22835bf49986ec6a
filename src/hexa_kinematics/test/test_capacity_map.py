"""The payload capacity map of the workspace against MuJoCo (docs/dynamics.md,
"Torque-feasible plans and capacity maps")."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from mujoco_reference import MujocoReference

from hexa_kinematics import Pose
from hexa_kinematics.dynamics import DynamicsModel, Payload
from hexa_kinematics.workspace import constant_orientation_workspace
from hexa_kinematics.workspace.capacity import capacity_map, write_capacity

MODEL = DynamicsModel.default()
COM = (0.01, 0.0, 0.04)
ACCEL = (0.5, 0.0, 2.0, 0.0, 0.0, 1.0)


def test_each_nodes_capacity_puts_a_drive_on_its_limit_in_mujoco(tmp_path: Path) -> None:
    vox = constant_orientation_workspace(MODEL.geometry, 0.012)
    cm = capacity_map(MODEL, vox, COM, ACCEL, mass=3.0)
    assert cm.positions.shape[0] == vox.count > 50
    assert np.isfinite(cm.static_kg).all() and (cm.static_kg > 0).all()
    rng = np.random.default_rng(0)
    for i in rng.choice(cm.positions.shape[0], 8, replace=False):
        pose = Pose(tuple(cm.positions[i]), (0.0, 0.0, 0.0, 1.0))
        for kg, accel, limit in ((cm.static_kg[i], None, 4.0), (cm.accel_kg[i], ACCEL, 10.0)):
            ref = MujocoReference(MODEL.with_payload(Payload.point(float(kg), COM)))
            tau, _ = ref.inverse_dynamics(pose, (0.0,) * 6, accel or (0.0,) * 6)
            assert np.abs(tau).max() == pytest.approx(limit, rel=1e-7)
        ref = MujocoReference(MODEL.with_payload(Payload.point(3.0, COM)))
        tau, _ = ref.inverse_dynamics(pose)
        assert cm.worst_torque[i] == pytest.approx(np.abs(tau).max(), rel=1e-7)
    table, figure = write_capacity(cm, tmp_path, MODEL.geometry.home_height)
    rows = list(csv.DictReader(line for line in table.open() if not line.startswith("#")))
    assert len(rows) == cm.positions.shape[0]
    assert float(rows[0]["static_kg"]) == pytest.approx(cm.static_kg[0], abs=1e-4)
    assert figure.stat().st_size > 10_000
    rep = cm.report((0.0, 0.0, MODEL.geometry.home_height))
    assert rep["static_capacity_kg"]["min"] <= rep["at_home"]["static_capacity_kg"]
