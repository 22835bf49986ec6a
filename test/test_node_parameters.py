"""A node started with a parameter outside its schema's range refuses it, naming it (exit 2)."""

from __future__ import annotations

import subprocess
import sys


def test_a_node_refuses_an_out_of_range_value_at_start() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "hexa_kinematics.ik_service_node", "--ros-args",
         "-p", "control_rate:=5.0", "-p", "plan_in_subprocess:=false"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert out.returncode == 2, out.stdout + out.stderr
    assert "control_rate" in out.stderr and "[10, 2000] Hz" in out.stderr, out.stderr
    assert "(5.0)" in out.stderr, out.stderr  # and the value it was given
