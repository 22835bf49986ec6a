"""Each node's parameter file lists exactly the node's parameters, with the built-in defaults."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from hexa_hil_bridge.hil_bridge_node import PARAMETERS as BRIDGE
from hexa_kinematics.ik_service_node import PARAMETERS as IK

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    ("path", "node", "params"),
    [
        ("src/hexa_hil_bridge/config/hexa_hil_bridge.yaml", "hil_bridge", BRIDGE),
        ("src/hexa_kinematics/config/ik_service.yaml", "ik_service", IK),
    ],
)
def test_parameter_file_matches_the_node(path: str, node: str, params: dict) -> None:
    text = (ROOT / path).read_text()
    values = yaml.safe_load(text)[node]["ros__parameters"]
    assert set(values) == set(params), set(values) ^ set(params)
    for name, param in params.items():
        assert values[name] == param.default, name
        # every parameter is described on its line
        line = next(ln for ln in text.splitlines() if ln.strip().startswith(f"{name}:"))
        assert "#" in line, f"{name} has no description in {path}"
