"""One set of drive numbers: the inertia model's drive section and the simulated target's plant
must describe the same motor and gear (docs/dynamics.md)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hexa_hil_bridge.target_config import TargetConfig
from hexa_kinematics.dynamics import Inertia

ROOT = Path(__file__).resolve().parents[1]


def test_inertia_drive_section_matches_the_target_plant() -> None:
    drive = Inertia.from_yaml(ROOT / "src/hexa_kinematics/config/inertia.yaml").drive
    plant = TargetConfig.from_yaml(ROOT / "src/hexa_hil_bridge/config/target_sim.yaml").plant
    assert drive.gear_ratio == plant.gear_ratio
    assert drive.torque_constant == plant.torque_constant
    assert drive.rotor_inertia == plant.rotor_inertia
    # the peak torque is what the plant's current limit gives at the drive shaft
    peak = plant.gear_ratio * plant.torque_constant * plant.current_limit
    assert drive.torque_limit_peak == pytest.approx(peak)
