"""Moved: the host cycle is :mod:`hexa_runtime.host_cycle` (this name keeps working)."""

from hexa_runtime.host_cycle import (
    LOOP_PRIORITY,
    PROFILE_MAX,
    STAGES,
    CycleController,
    CycleHardware,
    CycleSetpoints,
    HostCycle,
    HostCycleError,
)

__all__ = [
    "LOOP_PRIORITY", "PROFILE_MAX", "STAGES", "CycleController", "CycleHardware",
    "CycleSetpoints", "HostCycle", "HostCycleError",
]  # fmt: skip
