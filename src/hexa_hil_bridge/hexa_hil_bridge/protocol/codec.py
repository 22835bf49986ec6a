"""The fast codec of the 500 Hz loop: precompiled ``struct`` and int arithmetic, every frame CRC
checked (ROS-free; :mod:`.cantools_ref` is the reference it is tested against)."""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from typing import Any

from .checks import (
    _CRC_AFTER_ID,
    _CRC_TABLE,
    _CRC_XOROUT,
    _EFFORT_CMD_SCALE,
    _EFFORT_FB_SCALE,
    _POS_MASK,
    _VELOCITY_SCALE,
    ID_COMMAND,
    ID_EFFORT,
    ID_FEEDBACK,
    ID_HEARTBEAT,
    ID_STATUS,
    _crc_update,
)
from .messages import (
    PROTOCOL_VERSION,
    AxisFlag,
    Command,
    CrcError,
    Effort,
    Fault,
    Feedback,
    Heartbeat,
    LengthError,
    Message,
    Mode,
    RangeError,
    State,
    Status,
    UnknownIdError,
)

# --------------------------------------------------------------------------------------------
# Fast path
# --------------------------------------------------------------------------------------------

_CMD_BODY = struct.Struct("<Bhhh")  # bytes 1..7 of HOST_CMD_A/B
_STATUS = struct.Struct("<BBHBBBB")  # crc, counter|state, faults, rejected, tec, rec, boot
_MODES: tuple[Mode, ...] = tuple(Mode)
_STATES: tuple[State, ...] = tuple(State)
_AXIS_FLAGS: tuple[AxisFlag, ...] = tuple(AxisFlag(i) for i in range(16))
_FAULT_CACHE: dict[int, Fault] = {}


def _fault(raw: int) -> Fault:
    f = _FAULT_CACHE.get(raw)
    if f is None:
        f = _FAULT_CACHE[raw] = Fault(raw)
    return f


def _uint(value: int, bits: int, name: str) -> int:
    if not isinstance(value, int) or not 0 <= value < (1 << bits):
        raise RangeError(f"{name}={value!r} is not an unsigned {bits}-bit integer")
    return value


def _raw(value: float, scale: float, lo: int, hi: int, name: str) -> int:
    """round(value / scale) (as cantools does), checked against the raw range lo..hi."""
    try:
        raw = round(value / scale)
    except (ValueError, OverflowError):  # NaN, ±inf
        raise RangeError(f"{name}={value!r} is not a finite number") from None
    if not lo <= raw <= hi:
        raise RangeError(f"{name}={value!r} is outside {lo * scale:g}..{hi * scale:g}")
    return raw


def encode_heartbeat(
    counter: int, mode: Mode, version: int = PROTOCOL_VERSION
) -> tuple[int, bytes]:
    """``encode(Heartbeat(counter, mode, version))`` without the message object (hot path)."""
    mode_value = int(mode)
    if not 0 <= mode_value < len(_MODES):
        raise RangeError(f"mode={mode!r} is not a Mode")
    body = bytes((_uint(counter, 4, "counter") | (mode_value << 4), _uint(version, 8, "version")))
    crc = _crc_update(_CRC_AFTER_ID[ID_HEARTBEAT], body) ^ _CRC_XOROUT
    return ID_HEARTBEAT, bytes((crc,)) + body


def _encode_heartbeat(m: Heartbeat) -> tuple[int, bytes]:
    return encode_heartbeat(m.counter, m.mode, m.version)


def encode_command(group: int, counter: int, efforts: Sequence[float]) -> tuple[int, bytes]:
    """``encode(Command(group, counter, efforts))`` without the message object (hot path)."""
    if group != 0 and group != 1:
        raise RangeError(f"group={group!r} is not 0 or 1")
    if len(efforts) != 3:
        raise RangeError(f"a Command carries 3 efforts, got {len(efforts)}")
    s = _EFFORT_CMD_SCALE
    body = _CMD_BODY.pack(
        _uint(counter, 4, "counter"),
        _raw(efforts[0], s, -32768, 32767, "efforts[0]"),
        _raw(efforts[1], s, -32768, 32767, "efforts[1]"),
        _raw(efforts[2], s, -32768, 32767, "efforts[2]"),
    )
    arbitration_id = ID_COMMAND[group]
    crc = _crc_update(_CRC_AFTER_ID[arbitration_id], body) ^ _CRC_XOROUT
    return arbitration_id, bytes((crc,)) + body


def _encode_command(m: Command) -> tuple[int, bytes]:
    return encode_command(m.group, m.counter, m.efforts)


def _with_crc(arbitration_id: int, body: bytes) -> bytes:
    """The frame: its CRC byte, then ``body`` (bytes 1..DLC-1)."""
    crc = _crc_update(_CRC_AFTER_ID[arbitration_id], body) ^ _CRC_XOROUT
    return bytes((crc,)) + body


def encode_feedback(
    axis: int, counter: int, flags: int, position_counts: int, velocity: float
) -> tuple[int, bytes]:
    """``encode(Feedback(...))`` without the message object (the firmware's hot path)."""
    if not isinstance(axis, int) or not 0 <= axis <= 5:
        raise RangeError(f"axis={axis!r} is not 0..5")
    pos = position_counts
    if not isinstance(pos, int) or not 0 <= pos <= _POS_MASK:
        raise RangeError(f"position_counts={pos!r} is not unsigned 20-bit (use wrap_position)")
    v = (
        _uint(counter, 4, "counter")
        | (_uint(int(flags), 4, "flags") << 4)
        | (pos << 8)
        | ((_raw(velocity, _VELOCITY_SCALE, -2048, 2047, "velocity") & 0xFFF) << 28)
    )
    arbitration_id = ID_FEEDBACK[axis]
    return arbitration_id, _with_crc(arbitration_id, v.to_bytes(5, "little"))


def _encode_feedback(m: Feedback) -> tuple[int, bytes]:
    return encode_feedback(m.axis, m.counter, int(m.flags), m.position_counts, m.velocity)


def _encode_status(m: Status) -> tuple[int, bytes]:
    state = int(m.state)
    if not 0 <= state < len(_STATES):
        raise RangeError(f"state={m.state!r} is not a State")
    data = _STATUS.pack(
        0,
        _uint(m.counter, 4, "counter") | (state << 4),
        _uint(int(m.faults), 16, "faults"),
        _uint(m.rejected, 8, "rejected"),
        _uint(m.tec, 8, "tec"),
        _uint(m.rec, 8, "rec"),
        _uint(m.boot_count, 8, "boot_count"),
    )
    return ID_STATUS, _with_crc(ID_STATUS, data[1:])


_EFFORT_SHIFTS = (4, 12, 20, 28, 36, 44)  # in bytes 1..7 (after the CRC byte)
_EFFORT_NAMES = tuple(f"efforts[{i}]" for i in range(6))


def _encode_effort(m: Effort) -> tuple[int, bytes]:
    efforts = m.efforts
    if len(efforts) != 6:
        raise RangeError(f"an Effort carries 6 efforts, got {len(efforts)}")
    v = _uint(m.counter, 4, "counter")
    s = _EFFORT_FB_SCALE
    for e, shift, name in zip(efforts, _EFFORT_SHIFTS, _EFFORT_NAMES, strict=True):
        v |= (_raw(e, s, -128, 127, name) & 0xFF) << shift
    return ID_EFFORT, _with_crc(ID_EFFORT, v.to_bytes(7, "little"))


_ENCODERS: dict[type, Callable[[Any], tuple[int, bytes]]] = {
    Heartbeat: _encode_heartbeat,
    Command: _encode_command,
    Feedback: _encode_feedback,
    Status: _encode_status,
    Effort: _encode_effort,
}


def encode(msg: Message) -> tuple[int, bytes]:
    """Encode ``msg`` → (arbitration id, frame bytes), fast path; fills the CRC of host frames.

    Raises RangeError for a value that cannot be represented, TypeError for a non-message.
    """
    try:
        encoder = _ENCODERS[type(msg)]
    except KeyError:
        raise TypeError(f"not a protocol message: {type(msg).__name__}") from None
    try:
        return encoder(msg)
    except struct.error as e:  # pragma: no cover - every field is range-checked first
        raise RangeError(str(e)) from None


def _check_crc(arbitration_id: int, data: bytes) -> None:
    crc = _crc_update(_CRC_AFTER_ID[arbitration_id], data[1:]) ^ _CRC_XOROUT
    if crc != data[0]:
        raise CrcError(f"id 0x{arbitration_id:03X}: CRC byte 0x{data[0]:02X}, expected 0x{crc:02X}")


def _decode_heartbeat(arbitration_id: int, data: bytes) -> Heartbeat:
    _check_crc(arbitration_id, data)
    b1 = data[1]
    mode = b1 >> 4
    if mode >= len(_MODES):
        raise RangeError(f"heartbeat mode_request {mode} is not a Mode")
    return Heartbeat(b1 & 0xF, _MODES[mode], data[2])


def _decode_command(arbitration_id: int, data: bytes) -> Command:
    _check_crc(arbitration_id, data)
    b1, r0, r1, r2 = _CMD_BODY.unpack_from(data, 1)
    if b1 >> 4:
        raise RangeError(f"id 0x{arbitration_id:03X}: reserved bits {b1 >> 4:#x} are not 0")
    s = _EFFORT_CMD_SCALE
    return Command(arbitration_id - 0x100, b1 & 0xF, (r0 * s, r1 * s, r2 * s))


def feedback_fields(
    arbitration_id: int, data: bytes | bytearray
) -> tuple[int, int, int, float] | None:
    """(counter, flag bits, position counts, velocity) of a 6-byte TARGET_FB frame, or None if
    its CRC is wrong: :func:`decode` without the message object (the bridge's hot path)."""
    table = _CRC_TABLE
    crc = _CRC_AFTER_ID[arbitration_id]
    crc = table[crc ^ data[1]]
    crc = table[crc ^ data[2]]
    crc = table[crc ^ data[3]]
    crc = table[crc ^ data[4]]
    crc = table[crc ^ data[5]]
    if crc ^ _CRC_XOROUT != data[0]:
        return None
    v = int.from_bytes(data[1:], "little")
    vel = v >> 28
    return (
        v & 0xF,
        (v >> 4) & 0xF,
        (v >> 8) & _POS_MASK,
        (vel - 4096 if vel & 0x800 else vel) * _VELOCITY_SCALE,
    )


def _decode_feedback(arbitration_id: int, data: bytes) -> Feedback:
    _check_crc(arbitration_id, data)
    v = int.from_bytes(data[1:], "little")
    vel = v >> 28
    return Feedback(
        arbitration_id - 0x200,
        v & 0xF,
        _AXIS_FLAGS[(v >> 4) & 0xF],
        (v >> 8) & _POS_MASK,
        (vel - 4096 if vel & 0x800 else vel) * _VELOCITY_SCALE,
    )


def _decode_status(arbitration_id: int, data: bytes) -> Status:
    _check_crc(arbitration_id, data)
    _crc, b1, faults, rejected, tec, rec, boot = _STATUS.unpack(data)
    state = b1 >> 4
    if state >= len(_STATES):
        raise RangeError(f"status state {state} is not a State")
    return Status(b1 & 0xF, _STATES[state], _fault(faults), rejected, tec, rec, boot)


def _decode_effort(arbitration_id: int, data: bytes) -> Effort:
    _check_crc(arbitration_id, data)
    v = int.from_bytes(data[1:], "little")
    if v >> 52:
        raise RangeError(f"effort reserved bits {v >> 52:#x} are not 0")
    s = _EFFORT_FB_SCALE
    efforts = []
    for shift in _EFFORT_SHIFTS:
        raw = (v >> shift) & 0xFF
        efforts.append((raw - 256 if raw & 0x80 else raw) * s)
    return Effort(v & 0xF, tuple(efforts))


_DECODERS: dict[int, tuple[int, Callable[[int, bytes], Message]]] = {
    ID_HEARTBEAT: (3, _decode_heartbeat),
    **{i: (8, _decode_command) for i in ID_COMMAND},
    **{i: (6, _decode_feedback) for i in ID_FEEDBACK},
    ID_STATUS: (8, _decode_status),
    ID_EFFORT: (8, _decode_effort),
}


def _as_bytes(data: object) -> bytes:
    if isinstance(data, bytes):
        return data
    if isinstance(data, (bytearray, memoryview)):
        return bytes(data)
    raise LengthError(f"frame data must be bytes-like, got {type(data).__name__}")


def _lookup(arbitration_id: int) -> tuple[int, Callable[[int, bytes], Message]]:
    try:
        return _DECODERS[arbitration_id]
    except (KeyError, TypeError):
        raise UnknownIdError(f"unknown arbitration id {arbitration_id!r}") from None


def decode(arbitration_id: int, data: bytes | bytearray) -> Message:
    """Decode one frame, fast path.

    Raises UnknownIdError (id not in the protocol), LengthError (length != the DBC's DLC),
    CrcError, RangeError (enum value out of range, reserved bit set), and
    nothing else for any input.
    """
    length, decoder = _lookup(arbitration_id)
    data = _as_bytes(data)
    if len(data) != length:
        raise LengthError(
            f"id 0x{arbitration_id:03X}: {len(data)} data bytes, the DBC says {length}"
        )
    return decoder(arbitration_id, data)
