"""The hexa CAN protocol v2: constants, CRC, counters, positions and the fast codec.

ROS-free. The protocol itself lives in one DBC file (``protocol/hexa.dbc``, installed to
``share/hexa_hil_bridge/protocol/hexa.dbc``); ``docs/protocol.md`` is generated from it.

Conventions
-----------
* Classic CAN 2.0A, 11-bit ids, 1 Mbit/s, every signal little-endian (Intel), 500 Hz cycle.
* Host = ROS bridge (hil_bridge), target = C2000 DSP board (or target_sim).
* Units: torques (``efforts``) in N·m (joint-side torque about the ring axis), velocities in
  rad/s, positions in encoder counts with ``COUNTS_PER_REV`` = 2**20 counts per revolution of the
  drive angle q.
* Every frame, host's and target's, carries a CRC-8/AUTOSAR in byte 0, computed over the two
  bytes of the id (little-endian) followed by bytes 1..DLC-1 (see :func:`frame_crc`); protocol
  v1 had it on the host's frames only.
* Every frame carries a 4-bit rolling counter (see :func:`counter_ok`, :func:`next_counter`).
* Reserved bits are sent as 0; a frame with a reserved bit set does not decode (RangeError), so
  every frame that decodes re-encodes to exactly the same bytes.

The message types are in :mod:`.protocol_messages` (re-exported here). Two codecs with identical
results (the tests prove it byte for byte): :func:`encode` / :func:`decode` here, precompiled
``struct``/int arithmetic for the 500 Hz loop, and :mod:`.protocol_cantools`, the reference
through cantools and the DBC.

Encoding rounds each value to its signal's scale exactly like cantools does
(``round(value / scale)``, ties to even); a value whose raw integer does not fit the signal, a
non-finite value, or an enum/counter out of range raises :class:`RangeError`. Decoding raises
only :class:`ProtocolError` subclasses for malformed input.
"""

from __future__ import annotations

import functools
import math
import pathlib
import struct
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from .protocol_messages import (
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
    ProtocolError,
    RangeError,
    State,
    Status,
    UnknownIdError,
)

if TYPE_CHECKING:  # pragma: no cover - typing only; cantools is imported lazily
    import cantools.database.can

__all__ = [
    "COUNTS_PER_REV",
    "CYCLE_HZ",
    "HOST_IDS",
    "ID_COMMAND",
    "ID_EFFORT",
    "ID_FEEDBACK",
    "ID_HEARTBEAT",
    "ID_STATUS",
    "PROTOCOL_VERSION",
    "TARGET_IDS",
    "AxisFlag",
    "Command",
    "CrcError",
    "Effort",
    "Fault",
    "Feedback",
    "Heartbeat",
    "LengthError",
    "Message",
    "Mode",
    "PositionUnwrapper",
    "ProtocolError",
    "RangeError",
    "State",
    "Status",
    "UnknownIdError",
    "counter_ok",
    "counts_to_rad",
    "crc8",
    "dbc_path",
    "decode",
    "encode",
    "encode_command",
    "encode_feedback",
    "encode_heartbeat",
    "frame_crc",
    "load_database",
    "next_counter",
    "rad_to_counts",
    "wrap_position",
]

# --------------------------------------------------------------------------------------------
# Constants
# --------------------------------------------------------------------------------------------

CYCLE_HZ = 500
"""Control cycle: commands and feedback are sent every 1/CYCLE_HZ s (2 ms)."""
COUNTS_PER_REV = 1 << 20
"""Encoder counts per revolution of the drive angle q."""
POSITION_BITS = 20
"""Bits of the feedback's position: the low 20 bits of the multi-turn count (one turn)."""

ID_HEARTBEAT = 0x080
ID_COMMAND = (0x100, 0x101)
ID_FEEDBACK = (0x200, 0x201, 0x202, 0x203, 0x204, 0x205)
ID_STATUS = 0x280
ID_EFFORT = 0x281
HOST_IDS = frozenset({ID_HEARTBEAT, *ID_COMMAND})
"""Ids sent by the host."""
TARGET_IDS = frozenset({*ID_FEEDBACK, ID_STATUS, ID_EFFORT})
"""Ids sent by the target."""

_EFFORT_CMD_SCALE = 0.001  # N·m per raw unit, HOST_CMD_A/B (int16)
_VELOCITY_SCALE = 1.0 / 128.0  # rad/s per raw unit, TARGET_FB_k (int12)
_EFFORT_FB_SCALE = 0.1  # N·m per raw unit, TARGET_EFFORT (int8)
_POS_HALF = 1 << (POSITION_BITS - 1)
_POS_MASK = (1 << POSITION_BITS) - 1
_TWO_PI = 2.0 * math.pi

# --------------------------------------------------------------------------------------------
# DBC
# --------------------------------------------------------------------------------------------

_PACKAGE = "hexa_hil_bridge"
_DBC_RELATIVE = pathlib.Path("protocol") / "hexa.dbc"


def dbc_path() -> pathlib.Path:
    """Path of hexa.dbc: the installed share/ copy (ament index) if present, else the source."""
    try:
        from ament_index_python.packages import get_package_share_directory

        installed = pathlib.Path(get_package_share_directory(_PACKAGE)) / _DBC_RELATIVE
        if installed.is_file():
            return installed
    except (ImportError, LookupError, ValueError):  # not built / not installed / no ament
        pass
    return pathlib.Path(__file__).resolve().parents[1] / _DBC_RELATIVE


@functools.lru_cache(maxsize=1)
def load_database() -> cantools.database.can.Database:
    """The DBC loaded with cantools (cached: loaded once per process)."""
    import cantools.database

    db = cantools.database.load_file(str(dbc_path()), database_format="dbc")
    if not isinstance(db, cantools.database.can.Database):  # pragma: no cover
        raise TypeError(f"{dbc_path()} is not a CAN database")
    return db


# --------------------------------------------------------------------------------------------
# CRC and counters
# --------------------------------------------------------------------------------------------

_CRC_POLY = 0x2F
_CRC_INIT = 0xFF
_CRC_XOROUT = 0xFF


def _make_crc_table() -> bytes:
    table = bytearray(256)
    for i in range(256):
        c = i
        for _ in range(8):
            c = ((c << 1) ^ _CRC_POLY) & 0xFF if c & 0x80 else (c << 1) & 0xFF
        table[i] = c
    return bytes(table)


_CRC_TABLE = _make_crc_table()


def _crc_update(crc: int, data: bytes | bytearray | memoryview) -> int:
    """Run the (not yet xor-ed) CRC-8/AUTOSAR register ``crc`` over ``data``."""
    table = _CRC_TABLE
    for b in data:
        crc = table[crc ^ b]
    return crc


def crc8(data: bytes | bytearray | memoryview) -> int:
    """CRC-8/AUTOSAR of ``data``: poly 0x2F, init 0xFF, no reflection, xorout 0xFF.

    Check value: ``crc8(b"123456789") == 0xDF``.
    """
    return _crc_update(_CRC_INIT, data) ^ _CRC_XOROUT


def _id_bytes(arbitration_id: int) -> bytes:
    return bytes((arbitration_id & 0xFF, (arbitration_id >> 8) & 0xFF))


def frame_crc(arbitration_id: int, payload_without_crc: bytes | bytearray | memoryview) -> int:
    """CRC byte of a frame: crc8 over (id & 0xFF, id >> 8) + bytes 1..DLC-1 of the frame."""
    return crc8(_id_bytes(arbitration_id) + bytes(payload_without_crc))


# CRC register after the two id bytes, per id: the per-frame work is then only the payload.
_CRC_AFTER_ID = {i: _crc_update(_CRC_INIT, _id_bytes(i)) for i in HOST_IDS | TARGET_IDS}


def next_counter(c: int) -> int:
    """The counter after ``c``: (c + 1) mod 16."""
    return (c + 1) & 0xF


def counter_ok(last: int | None, new: int, max_gap: int = 3) -> bool:
    """Whether a receiver accepts counter ``new`` after the last accepted ``last`` on that id.

    Accepted: ``new`` is 1..max_gap ahead of ``last`` (mod 16), or ``last`` is None (first frame
    after boot/reset). Equal (repeated) or further ahead (stale/jump) is rejected.
    """
    if not 0 <= new <= 0xF:
        return False
    if last is None:
        return True
    return 1 <= ((new - last) & 0xF) <= max_gap


# --------------------------------------------------------------------------------------------
# Positions
# --------------------------------------------------------------------------------------------


def counts_to_rad(counts: int) -> float:
    """Multi-turn encoder counts → drive angle in rad (2π per 2**20 counts)."""
    return counts * _TWO_PI / COUNTS_PER_REV


def rad_to_counts(rad: float) -> int:
    """Drive angle in rad → multi-turn encoder counts (rounded to the nearest count)."""
    return round(rad * COUNTS_PER_REV / _TWO_PI)


def wrap_position(counts: int) -> int:
    """The 20-bit wire value (0..2**20-1) of a multi-turn count: its low 20 bits, the angle
    within the turn."""
    return counts & _POS_MASK


def _signed_step(delta: int) -> int:
    """``delta`` as the shortest signed step modulo one turn (-2**19..2**19-1 counts)."""
    return ((delta + _POS_HALF) & _POS_MASK) - _POS_HALF


class PositionUnwrapper:
    """Host side: rebuilds the continuous multi-turn count from the wrapping 20-bit wire value.

    Each update adds the shortest signed step (modulo one turn) from the previous wire value, so
    it stays exact while a drive moves less than 2**19 counts (half a turn) between two frames
    (at 20 rad/s, the fastest a drive goes, that is 157 ms without a frame). Without
    ``initial_counts`` the first update returns the wire value itself (the angle within the turn,
    0..2π: on the ring every turn of a carriage is the same place); with it, the first update
    returns the multi-turn count nearest to ``initial_counts`` whose low 20 bits match.
    """

    __slots__ = ("_initial", "_last_wire", "_counts")

    def __init__(self, initial_counts: int | None = None) -> None:
        self._initial = initial_counts
        self._last_wire: int | None = None
        self._counts = 0

    def update(self, wire_counts: int) -> int:
        """Feed one wire value (20-bit; other ints are wrapped first); returns counts."""
        wire = wire_counts & 0xFFFFF  # wrap_position, inline (hot path)
        last = self._last_wire
        if last is None:
            if self._initial is None:
                self._counts = wire
            else:
                self._counts = self._initial + _signed_step(wire - self._initial)
        else:
            self._counts += ((wire - last + 0x80000) & 0xFFFFF) - 0x80000
        self._last_wire = wire
        return self._counts

    def peek(self, wire_counts: int) -> int:
        """What :meth:`update` would return for this wire value, without taking it (so that a
        frame found implausible never moves the multi-turn count)."""
        wire = wire_counts & 0xFFFFF
        last = self._last_wire
        if last is None:
            return (
                wire
                if self._initial is None
                else self._initial + _signed_step(wire - self._initial)
            )
        return self._counts + ((wire - last + 0x80000) & 0xFFFFF) - 0x80000

    def accept(self, wire_counts: int, counts: int) -> None:
        """Take a wire value whose count :meth:`peek` returned: :meth:`update` without
        computing it again (the bridge's hot path)."""
        self._last_wire = wire_counts & 0xFFFFF
        self._counts = counts

    def reset(self) -> None:
        """Forget the history: the next update starts as after construction."""
        self._last_wire = None
        self._counts = 0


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


# --------------------------------------------------------------------------------------------
# cantools path (reference; the tests check the fast path against it)
# --------------------------------------------------------------------------------------------
