"""The simulated target's firmware configuration and fault injection (the ``firmware:`` and
``faults:`` sections of target_sim.yaml), checked; :mod:`.firmware` runs them."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from hexa_runtime.yaml_config import check_mapping

from . import protocol as p
from .errors import HilBridgeError

__all__ = ["FaultInjection", "FirmwareConfig", "FirmwareConfigError"]


class FirmwareConfigError(HilBridgeError, ValueError):
    """A firmware or fault-injection parameter is unknown or out of range."""


def _check_number(section: str, name: str, value: Any, *, minimum: float = 0.0) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise FirmwareConfigError(f"{section}.{name}: must be a finite number, got {value!r}")
    if value < minimum:
        raise FirmwareConfigError(f"{section}.{name}: must be >= {minimum}, got {value!r}")


def _from_mapping(cls: Any, section: str, data: Mapping[str, Any] | None) -> Any:
    if data is None:
        return cls()
    known = {f.name for f in fields(cls)}
    check_mapping(data, known, FirmwareConfigError, section=section)
    try:
        return cls(**dict(data))
    except TypeError as exc:
        raise FirmwareConfigError(f"{section}: {exc}") from None


@dataclass(frozen=True)
class FirmwareConfig:
    """Firmware parameters (times in seconds, torques in N·m joint side)."""

    boot_time: float = 0.1  # BOOT -> IDLE
    heartbeat_timeout: float = 0.15  # 7.5 heartbeat periods
    command_timeout: float = 0.02  # 10 cycles at 500 Hz, while ENABLED
    torque_limit: float = 12.0  # |effort| beyond this: the frame is rejected (range)
    counter_max_gap: int = 3  # counter_ok(): accepted 1..max_gap ahead
    error_window: float = 1.0  # window of the rejection-burst faults
    crc_error_limit: int = 10  # more than this many in the window: CRC_ERRORS
    counter_error_limit: int = 10  # ... COUNTER_ERRORS
    range_error_limit: int = 10  # ... RANGE_ERRORS
    stall_torque: float = 8.0  # AXIS_STUCK: |commanded torque| at least this ...
    stall_velocity: float = 0.05  # ... and |velocity estimate| below this [rad/s] ...
    stall_time: float = 0.3  # ... for this long
    encoder_max_speed: float = 100.0  # [rad/s] a larger encoder step is an ENCODER_FAULT
    status_period: float | None = None  # TARGET_STATUS period; None: from the DBC (40 ms)
    effort_period: float | None = None  # TARGET_EFFORT period; None: from the DBC (40 ms)

    def __post_init__(self) -> None:
        s = "firmware"
        for name in ("boot_time", "error_window", "stall_torque", "stall_velocity", "stall_time"):
            _check_number(s, name, getattr(self, name))
        for name in ("heartbeat_timeout", "command_timeout", "torque_limit", "encoder_max_speed"):
            _check_number(s, name, getattr(self, name), minimum=1e-9)
        for name in ("status_period", "effort_period"):
            if getattr(self, name) is not None:
                _check_number(s, name, getattr(self, name), minimum=1e-9)
        for name in ("counter_max_gap", "crc_error_limit", "counter_error_limit"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < (1 if "gap" in name else 0):
                raise FirmwareConfigError(f"{s}.{name}: must be a non-negative integer, got {v!r}")
        v = self.range_error_limit
        if not isinstance(v, int) or isinstance(v, bool) or v < 0:
            raise FirmwareConfigError(f"{s}.range_error_limit: must be an integer >= 0, got {v!r}")
        if self.counter_max_gap > 15:
            raise FirmwareConfigError(f"{s}.counter_max_gap: must be 1..15")

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None) -> FirmwareConfig:
        return _from_mapping(cls, "firmware", data)


@dataclass
class FaultInjection:
    """Fault-injection knobs; settable from YAML (``faults:``) and at run time.

    Fractions are probabilities per frame. ``tx_bit_flip`` flips one random bit of a sent frame
    (the frame then fails its CRC at the host).
    """

    rx_drop: float = 0.0  # fraction of received frames lost before the firmware sees them
    tx_drop: float = 0.0  # fraction of sent frames lost
    tx_delay_cycles: int = 0  # sent frames leave N cycles late
    tx_bit_flip: float = 0.0  # fraction of sent frames with one flipped bit
    silent: bool = False  # send nothing (the firmware keeps running)
    stuck_axis: int | None = None  # this axis ignores torque, its position frozen
    dead_axis: int | None = None  # this axis's motor gives no torque (a lost drive)
    encoder_noise_axis: int | None = None  # add noise to this axis's encoder reading ...
    encoder_noise_counts: int = 0  # ... uniform in ±counts
    reboot_at: float | None = None  # [s] firmware time of a one-shot reboot
    seed: int = 0  # of the injection's random generator

    def __post_init__(self) -> None:
        s = "faults"
        for name in ("rx_drop", "tx_drop", "tx_bit_flip"):
            _check_number(s, name, getattr(self, name))
            if getattr(self, name) > 1.0:
                raise FirmwareConfigError(f"{s}.{name}: must be a fraction in [0, 1]")
        for name in ("tx_delay_cycles", "encoder_noise_counts", "seed"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise FirmwareConfigError(f"{s}.{name}: must be an integer >= 0, got {v!r}")
        for name in ("stuck_axis", "dead_axis", "encoder_noise_axis"):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, int) or isinstance(v, bool) or not 0 <= v < 6):
                raise FirmwareConfigError(f"{s}.{name}: must be null or an axis 0..5, got {v!r}")
        if not isinstance(self.silent, bool):
            raise FirmwareConfigError(f"{s}.silent: must be true or false")
        if self.reboot_at is not None:
            _check_number(s, "reboot_at", self.reboot_at)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None) -> FaultInjection:
        return _from_mapping(cls, "faults", data)


def _dbc_period(arbitration_id: int, default: float) -> float:
    """GenMsgCycleTime of a message in the DBC [s], or ``default`` if cantools/DBC is missing."""
    try:
        cycle_ms = p.load_database().get_message_by_frame_id(arbitration_id).cycle_time
    except Exception:  # noqa: BLE001 - no cantools or no DBC: the documented constant
        return default
    return default if not cycle_ms else cycle_ms / 1000.0
