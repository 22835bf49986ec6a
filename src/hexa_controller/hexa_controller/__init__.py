"""Trajectory/setpoint controller of the hexa 6-DOF parallel mechanism.

Skeleton: the nodes come with later issues.
"""

from hexa_runtime.compiled import require as _require

__version__ = "0.1.0"

# The compiled steady cycle (_fastctl) is optional (supervisor.py falls back to the Python
# reference); under HEXA_REQUIRE_COMPILED=1 a missing one is an ImportError here, at once.
_require("hexa_controller._fastctl", "HEXA_CONTROLLER_PURE")
