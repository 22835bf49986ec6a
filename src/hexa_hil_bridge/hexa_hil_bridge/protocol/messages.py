"""The messages of the hexa CAN protocol as Python values: enums, one frozen dataclass per frame
type, and the codec's errors (:mod:`.codec` encodes and decodes them; docs/protocol.md)."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Union

from ..errors import HilBridgeError

__all__ = [
    "PROTOCOL_VERSION", "AxisFlag", "Command", "CrcError", "Effort", "Fault", "Feedback",
    "Heartbeat", "LengthError", "Message", "Mode", "ProtocolError", "RangeError", "State",
    "Status", "UnknownIdError",
]  # fmt: skip

PROTOCOL_VERSION = 2
"""Value of the heartbeat's protocol_version signal."""

# --------------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------------


class ProtocolError(HilBridgeError, ValueError):
    """Base of every codec error: a frame that does not decode, or a value that cannot be sent."""


class UnknownIdError(ProtocolError):
    """The arbitration id is not part of the protocol."""


class LengthError(ProtocolError):
    """The frame's length differs from the DBC's DLC for its id (or the data is not bytes)."""


class CrcError(ProtocolError):
    """A host frame whose CRC byte does not match :func:`frame_crc`."""


class RangeError(ProtocolError):
    """A value not representable in its signal, an enum value out of range, or a reserved bit."""


# --------------------------------------------------------------------------------------------
# Enums and flags
# --------------------------------------------------------------------------------------------


class Mode(enum.IntEnum):
    """hb_mode_request: the mode the host requests (4..15 are invalid on the wire)."""

    DISABLE = 0
    ENABLE = 1
    ESTOP = 2
    FAULT_RESET = 3


class State(enum.IntEnum):
    """st_state: the target's state machine (5..15 are invalid on the wire)."""

    BOOT = 0
    IDLE = 1
    ENABLED = 2
    FAULT = 3
    ESTOP = 4


class Fault(enum.IntFlag):
    """st_faults: latched fault bits of the target (bits 12..15 unused, kept if set)."""

    COMMAND_TIMEOUT = 1 << 0
    HEARTBEAT_TIMEOUT = 1 << 1
    CRC_ERRORS = 1 << 2
    COUNTER_ERRORS = 1 << 3
    RANGE_ERRORS = 1 << 4
    AXIS_STUCK = 1 << 5
    ENCODER_FAULT = 1 << 6
    REBOOTED = 1 << 7
    BUS_ERROR = 1 << 8
    VERSION_MISMATCH = 1 << 9
    ESTOP = 1 << 10
    OVERLOAD = 1 << 11


class AxisFlag(enum.IntFlag):
    """Feedback axis flags (bits 4..7 of byte 0 of TARGET_FB_k, shifted down by 4)."""

    ENABLED = 1
    FAULT = 2
    BRAKE = 4
    SATURATED = 8


# --------------------------------------------------------------------------------------------
# Messages
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Heartbeat:
    """HOST_HEARTBEAT (0x080, host→target, 20 ms and at once on a mode change).

    counter: 4-bit rolling counter; mode: requested mode; version: protocol version (uint8).
    """

    counter: int
    mode: Mode
    version: int = PROTOCOL_VERSION


@dataclass(frozen=True, slots=True)
class Command:
    """HOST_CMD_A/B (0x100 + group, host→target, 2 ms).

    group: 0 = axes 0..2 (drive_a1, drive_b1, drive_a2) on 0x100, 1 = axes 3..5 (drive_b2,
    drive_a3, drive_b3) on 0x101; counter: 4-bit; efforts: three joint-side torques in N·m,
    resolution 0.001 N·m, range -32.768..32.767.
    """

    group: int
    counter: int
    efforts: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Feedback:
    """TARGET_FB_k (0x200 + axis, target→host, 2 ms).

    axis: 0..5; counter: 4-bit; flags: axis flags; position_counts: the unsigned 20-bit wire
    value (low 20 bits of the multi-turn count, 2**20 counts/rev: the angle within the turn;
    see :class:`PositionUnwrapper`); velocity: rad/s, resolution 1/128, range -16..15.992.
    """

    axis: int
    counter: int
    flags: AxisFlag
    position_counts: int
    velocity: float


@dataclass(frozen=True, slots=True)
class Status:
    """TARGET_STATUS (0x280, target→host, 40 ms).

    counter: 4-bit; state; faults: latched fault bits; rejected: wrapping count of rejected host
    frames (uint8); tec/rec: CAN error counters (uint8); boot_count: wrapping boot counter
    (uint8).
    """

    counter: int
    state: State
    faults: Fault
    rejected: int
    tec: int
    rec: int
    boot_count: int


@dataclass(frozen=True, slots=True)
class Effort:
    """TARGET_EFFORT (0x281, target→host, 40 ms).

    counter: 4-bit; efforts: the applied torques of axes 0..5 in N·m (6 values), resolution
    0.1 N·m, range -12.8..12.7.
    """

    counter: int
    efforts: tuple[float, ...]


Message = Union[Heartbeat, Command, Feedback, Status, Effort]  # noqa: UP007 (runtime alias, py3.10)
