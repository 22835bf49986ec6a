"""Type stub of the compiled steady ENABLED cycle (_fastctl.c): Controller.update_values."""

from collections.abc import Sequence
from typing import Any

class Cycle:
    def __init__(
        self,
        gains: Sequence[Any],
        derivative_position: bool,
        feedback_max_age: float,
        setpoint_max_age: float,
        max_setpoint_step: float,
        max_following_error: float,
        latency_compensation: bool,
        align_setpoint: bool,
        acceleration_from_velocity: bool,
        commands: Any,
        enabled: Any,
        no_cause: Any,
        zero: tuple[float, ...],
    ) -> None: ...
    def update(
        self,
        controller: Any,
        sp_positions: Sequence[float] | None,
        sp_velocities: Sequence[float] | None,
        sp_accelerations: Sequence[float] | None,
        sp_age: float,
        sp_stamp: float | None,
        positions: Sequence[float] | None,
        velocities: Sequence[float] | None,
        age: float,
        stamp: float | None,
        dt: float,
        sp_efforts: Sequence[float] | None = None,
        /,
    ) -> Any: ...
    def counts(self) -> tuple[int, int]: ...
