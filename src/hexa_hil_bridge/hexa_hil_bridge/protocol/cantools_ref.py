"""The reference codec of the hexa CAN protocol: every frame through cantools and hexa.dbc.

Slow, and independent of :mod:`.codec`'s struct code, which the tests hold against it frame
for frame (and ``bench.codec`` times against it)."""

from __future__ import annotations

import enum
from typing import Any

from . import messages as m
from .checks import (
    ID_COMMAND,
    ID_EFFORT,
    ID_FEEDBACK,
    ID_HEARTBEAT,
    ID_STATUS,
    frame_crc,
    load_database,
)
from .codec import _as_bytes

__all__ = ["decode_cantools", "encode_cantools"]

_CMD_SIGNALS = (
    ("cmd_a", ("effort_drive_a1", "effort_drive_b1", "effort_drive_a2")),
    ("cmd_b", ("effort_drive_b2", "effort_drive_a3", "effort_drive_b3")),
)
_FB_FLAG_SIGNALS = (("enabled", 1), ("fault", 2), ("brake", 4), ("saturated", 8))


def _signals_of(msg: m.Message) -> tuple[int, dict[str, int | float]]:
    """Arbitration id and the DBC signal values (physical units) of a message, CRC 0."""
    if isinstance(msg, m.Heartbeat):
        return ID_HEARTBEAT, {
            "hb_crc": 0,
            "hb_counter": msg.counter,
            "hb_mode_request": int(msg.mode),
            "hb_protocol_version": msg.version,
        }
    if isinstance(msg, m.Command):
        if msg.group not in (0, 1):
            raise m.RangeError(f"group={msg.group!r} is not 0 or 1")
        if len(msg.efforts) != 3:
            raise m.RangeError(f"a Command carries 3 efforts, got {len(msg.efforts)}")
        p, names = _CMD_SIGNALS[msg.group]
        sig: dict[str, int | float] = {f"{p}_crc": 0, f"{p}_counter": msg.counter}
        sig[f"{p}_reserved"] = 0
        sig.update({f"{p}_{n}": e for n, e in zip(names, msg.efforts, strict=True)})
        return ID_COMMAND[msg.group], sig
    if isinstance(msg, m.Feedback):
        if not isinstance(msg.axis, int) or not 0 <= msg.axis <= 5:
            raise m.RangeError(f"axis={msg.axis!r} is not 0..5")
        p = f"fb{msg.axis}"
        flags = int(msg.flags)
        if not 0 <= flags <= 15:
            raise m.RangeError(f"flags={msg.flags!r} is not 4-bit")
        sig = {f"{p}_crc": 0, f"{p}_counter": msg.counter}
        sig.update({f"{p}_{n}": int(bool(flags & bit)) for n, bit in _FB_FLAG_SIGNALS})
        sig[f"{p}_position"] = msg.position_counts
        sig[f"{p}_velocity"] = msg.velocity
        return ID_FEEDBACK[msg.axis], sig
    if isinstance(msg, m.Status):
        return ID_STATUS, {
            "st_crc": 0,
            "st_counter": msg.counter,
            "st_state": int(msg.state),
            "st_faults": int(msg.faults),
            "st_rejected_frames": msg.rejected,
            "st_tec": msg.tec,
            "st_rec": msg.rec,
            "st_boot_count": msg.boot_count,
        }
    if isinstance(msg, m.Effort):
        if len(msg.efforts) != 6:
            raise m.RangeError(f"an Effort carries 6 efforts, got {len(msg.efforts)}")
        sig = {"eff_crc": 0, "eff_counter": msg.counter, "eff_reserved": 0}
        sig.update({f"eff_applied_{i}": e for i, e in enumerate(msg.efforts)})
        return ID_EFFORT, sig
    raise TypeError(f"not a protocol message: {type(msg).__name__}")


def encode_cantools(msg: m.Message) -> tuple[int, bytes]:
    """:func:`encode` through cantools and the DBC (slow; the reference for the tests).

    Each value is rounded like cantools does and checked against the raw range of its signal
    (so the edges behave exactly as in the fast path), then cantools packs the frame; the CRC
    is computed over the packed bytes and written into the CRC signal.
    """
    arbitration_id, sig = _signals_of(msg)
    db = load_database()
    message = db.get_message_by_frame_id(arbitration_id)
    for s in message.signals:
        value = sig[s.name]
        if isinstance(value, enum.Enum) or not isinstance(value, (int, float)):
            raise m.RangeError(f"{s.name}={value!r} is not a number")
        try:
            raw = s.conversion.numeric_scaled_to_raw(value)
        except (ValueError, OverflowError):
            raise m.RangeError(f"{s.name}={value!r} is not a finite number") from None
        lo, hi = (
            (-(1 << (s.length - 1)), (1 << (s.length - 1)) - 1)
            if s.is_signed
            else (
                0,
                (1 << s.length) - 1,
            )
        )
        if s.choices is not None and raw not in s.choices:
            raise m.RangeError(f"{s.name}={value!r} is not one of {dict(s.choices)}")
        if not isinstance(raw, int) or not lo <= raw <= hi:
            raise m.RangeError(f"{s.name}={value!r} is not representable")
    data = message.encode(sig, scaling=True, strict=False)
    crc_signal = message.signals[0]  # the CRC: byte 0, sorted by start bit
    sig[crc_signal.name] = frame_crc(arbitration_id, data[1:])
    data = message.encode(sig, scaling=True, strict=False)
    return arbitration_id, bytes(data)


def decode_cantools(arbitration_id: int, data: bytes | bytearray) -> m.Message:
    """:func:`decode` through cantools and the DBC (slow; the reference for the tests)."""
    data = _as_bytes(data)
    db = load_database()
    try:
        message = db.get_message_by_frame_id(arbitration_id)
    except (KeyError, TypeError):
        raise m.UnknownIdError(f"unknown arbitration id {arbitration_id!r}") from None
    if len(data) != message.length:
        raise m.LengthError(
            f"id 0x{arbitration_id:03X}: {len(data)} data bytes, the DBC says {message.length}"
        )
    sig = message.decode(data, decode_choices=False, scaling=True)
    if not isinstance(sig, dict):  # pragma: no cover - no container messages in the DBC
        raise m.UnknownIdError(f"id 0x{arbitration_id:03X} is a container message")
    crc = frame_crc(arbitration_id, data[1:])
    if sig[message.signals[0].name] != crc:
        raise m.CrcError(f"id 0x{arbitration_id:03X}: CRC mismatch, expected 0x{crc:02X}")
    try:
        return _message_of(arbitration_id, sig)
    except ValueError as e:  # enum out of range
        raise m.RangeError(f"id 0x{arbitration_id:03X}: {e}") from None


def _message_of(arbitration_id: int, sig: dict[str, Any]) -> m.Message:
    if arbitration_id == ID_HEARTBEAT:
        return m.Heartbeat(
            sig["hb_counter"], m.Mode(sig["hb_mode_request"]), sig["hb_protocol_version"]
        )
    if arbitration_id in ID_COMMAND:
        group = arbitration_id - ID_COMMAND[0]
        p, names = _CMD_SIGNALS[group]
        if sig[f"{p}_reserved"]:
            raise ValueError("reserved bits are not 0")
        e = tuple(sig[f"{p}_{n}"] for n in names)
        return m.Command(group, sig[f"{p}_counter"], (e[0], e[1], e[2]))
    if arbitration_id in ID_FEEDBACK:
        axis = arbitration_id - ID_FEEDBACK[0]
        p = f"fb{axis}"
        flags = sum(bit for n, bit in _FB_FLAG_SIGNALS if sig[f"{p}_{n}"])
        return m.Feedback(
            axis, sig[f"{p}_counter"], m.AxisFlag(flags), sig[f"{p}_position"], sig[f"{p}_velocity"]
        )
    if arbitration_id == ID_STATUS:
        return m.Status(
            sig["st_counter"],
            m.State(sig["st_state"]),
            m.Fault(sig["st_faults"]),
            sig["st_rejected_frames"],
            sig["st_tec"],
            sig["st_rec"],
            sig["st_boot_count"],
        )
    if sig["eff_reserved"]:
        raise ValueError("reserved bits are not 0")
    return m.Effort(sig["eff_counter"], tuple(sig[f"eff_applied_{i}"] for i in range(6)))
