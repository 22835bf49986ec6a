"""The protocol's constants and ids, the DBC, the CRC-8, the rolling counters and the position units
(ROS-free)."""

from __future__ import annotations

import functools
import math
import pathlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover - typing only; cantools is imported lazily
    import cantools.database.can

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
    return pathlib.Path(__file__).resolve().parents[2] / _DBC_RELATIVE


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
