"""The bridge's feedback path: the six TARGET_FB_k streams into multi-turn drive positions.

:class:`FeedbackAxes` takes one feedback frame at a time and says what became of it (a result
code); the positions, velocities and flag bits it holds change only when a frame is taken. The
rules (docs/protocol.md, "Counters" and "Plausibility"): a frame is taken only when its CRC
holds, its counter is one ahead of the last frame taken on its axis, and the motion explains it
(position step within ``max_drive_speed``, velocity change within ``max_drive_acceleration``,
position step within what the two velocities say). A frame with any other counter is held: the
next frame is taken if it is one ahead of the held one and consistent with it. A forged frame
whose CRC passed so never gets through: the genuine frame after it cannot be one ahead of it
without repeating the last one taken.

This Python class is the reference. ``_fastbridge`` (C) implements the same class for the
500 Hz hot path; :func:`make_feedback_axes` picks it when it is built (``HEXA_BRIDGE_PURE=1``:
never), and a test holds both to the same results, bit for bit.
"""

from __future__ import annotations

import math
from typing import Any

from .compiled import compiled
from .protocol import checks as _checks
from .protocol.codec import feedback_fields as _feedback_fields

__all__ = [
    "COMPLETE",
    "COUNTER",
    "CRC",
    "HELD",
    "IMPLAUSIBLE",
    "TAKEN",
    "FeedbackAxes",
    "make_feedback_axes",
]

# Result codes of FeedbackAxes.take / take_fields.
TAKEN = 0  #: taken; the set of six is not complete yet
COMPLETE = 1  #: taken, and every axis has reported since the last set: a new drive state
CRC = 2  #: the CRC failed (nothing else was looked at)
HELD = 3  #: held, waiting for the next frame to continue it (an axis's first frame, or its first
#: after a stale gap or forget_counters): not an error
COUNTER = 4  #: its counter did not continue the axis: counted; held unless it repeats the last
IMPLAUSIBLE = 5  #: the counter continued, the motion did not explain the step: dropped

_FB_STALE_CYCLES = 8  #: a frame this many cycles after the last taken starts its axis again
_V_LSB = 1.0 / 128.0  #: rad/s, the wire velocity's resolution
_V_WIRE = 15.99  #: rad/s; a wire velocity this large may be clipped: no consistency check
_TWO_PI = 2.0 * math.pi
_CPR = _checks.COUNTS_PER_REV
_Q_LSB = _TWO_PI / _CPR  #: rad, the wire position's resolution
_POS_MASK = (1 << _checks.POSITION_BITS) - 1
_HALF = 1 << (_checks.POSITION_BITS - 1)


class FeedbackAxes:
    """Per-axis feedback state of the six drives (see the module docstring)."""

    __slots__ = (
        "_dt",
        "_stale",
        "_two_dt",
        "_speed",
        "_acc",
        "_counter",
        "_last_t",
        "_held",
        "_wire",
        "_counts",
        "positions",
        "velocities",
        "flag_bits",
        "_fresh",
    )

    def __init__(
        self, cycle_hz: float, max_drive_speed: float, max_drive_acceleration: float
    ) -> None:
        self._dt = 1.0 / cycle_hz
        self._stale = _FB_STALE_CYCLES / cycle_hz  # s
        self._two_dt = 2.0 / cycle_hz  # s, the least time a step is allowed (two cycles)
        self._speed = max_drive_speed
        self._acc = max_drive_acceleration
        self._counter: list[int | None] = [None] * 6  # of the last frame taken per axis
        self._last_t: list[float | None] = [None] * 6  # its stamp
        self._held: list[tuple[int, int, float] | None] = [None] * 6  # (counter, wire, velocity)
        self._wire: list[int | None] = [None] * 6  # the unwrapper: last wire value taken ...
        self._counts = [0] * 6  # ... and the multi-turn count it gave
        self.positions = [math.nan] * 6  #: rad, multi-turn, of the last frame taken per axis
        self.velocities = [math.nan] * 6  #: rad/s
        self.flag_bits = [0] * 6  #: the four AxisFlag bits
        self._fresh = 0  # bit mask of the axes taken since the last complete set

    @property
    def fresh(self) -> int:
        """Bit mask of the axes taken since the last complete set (0: none pending)."""
        return self._fresh

    def take(self, axis: int, data: bytes | bytearray, stamp: float) -> int:
        """One 6-byte TARGET_FB frame of ``axis`` (0..5) received at ``stamp`` (s)."""
        fields = _feedback_fields(0x200 + axis, data)  # CRC-checked decode of the codec
        if fields is None:
            return CRC
        counter, flag_bits, wire, velocity = fields
        return self.take_fields(axis, counter, flag_bits, wire, velocity, stamp)

    def take_fields(
        self, a: int, counter: int, flag_bits: int, wire: int, velocity: float, stamp: float
    ) -> int:
        """One CRC-checked feedback frame, decoded: counter, flag bits, 20-bit wire position
        (counts), velocity (rad/s). Counter, flag bits and wire are taken modulo their widths."""
        counter &= 0xF
        flag_bits &= 0xF
        wire &= _POS_MASK
        last_counter = self._counter[a]
        last_t = self._last_t[a]
        if last_t is not None and stamp - last_t > self._stale:
            last_counter = None  # the 4-bit counter may have wrapped since: start again
        v0 = self.velocities[a]
        if last_counter is None or (counter - last_counter) & 0xF != 1:
            held = self._held[a]
            if (
                held is None
                or (counter - held[0]) & 0xF != 1
                or not self._consistent(
                    (((wire - held[1] + _HALF) & _POS_MASK) - _HALF) * _TWO_PI / _CPR,
                    held[2],
                    velocity,
                )
            ):
                # wait for the next frame to continue this one (a repeat never can)
                self._held[a] = None if counter == last_counter else (counter, wire, velocity)
                return HELD if last_counter is None else COUNTER
            v0 = math.nan  # a new start after the held frame: only the speed bound below
        self._held[a] = None
        last_wire = self._wire[a]
        counts = (
            wire
            if last_wire is None
            else self._counts[a] + ((wire - last_wire + _HALF) & _POS_MASK) - _HALF
        )
        q = counts * _TWO_PI / _CPR
        if last_t is not None:
            dq = q - self.positions[a]
            # the allowed step grows with the time since the last good frame
            gap = stamp - last_t
            two = self._two_dt
            allowed = self._speed * (two if two > gap else gap)  # max(gap, two), NaN as max
            if abs(dq) > allowed or not self._consistent(dq, v0, velocity):
                return IMPLAUSIBLE
        self._counter[a] = counter
        self._wire[a] = wire
        self._counts[a] = counts
        self._last_t[a] = stamp
        self.positions[a] = q
        self.velocities[a] = velocity
        self.flag_bits[a] = flag_bits
        fresh = self._fresh | (1 << a)
        if fresh == 0x3F:
            self._fresh = 0
            return COMPLETE
        self._fresh = fresh
        return TAKEN

    def _consistent(self, dq: float, v0: float, v1: float) -> bool:
        """Whether a frame one after the last taken on its axis agrees with it: velocity
        ``v0`` → ``v1`` within the acceleration bound, the step ``dq`` within what the two
        velocities say (docs/protocol.md, "Plausibility")."""
        acc = self._acc
        if not acc or not abs(v0) < _V_WIRE:
            return True  # off, or the velocity before unknown (none yet: NaN; clipped on the wire)
        dt = self._dt
        dv = abs(v1 - v0)
        if dv > acc * dt + 2.0 * _V_LSB:
            return False
        if abs(v1) >= _V_WIRE:
            return True  # reached the wire's limit from near it; the true speed may be higher
        return abs(dq - 0.5 * dt * (v0 + v1)) <= dt * (dv + 0.25 * acc * dt + _V_LSB) + 2.0 * _Q_LSB

    def resync(self) -> None:
        """Forget the multi-turn counts: the next frames start from the angles within the turn."""
        self._wire = [None] * 6
        self._counts = [0] * 6
        self.positions = [math.nan] * 6
        self._last_t = [None] * 6
        self._fresh = 0

    def forget_counters(self) -> None:
        """Frames were dropped (a backlog): each axis starts again with two consecutive frames."""
        self._counter = [None] * 6


def make_feedback_axes(
    cycle_hz: float, max_drive_speed: float, max_drive_acceleration: float
) -> Any:
    """The compiled :class:`FeedbackAxes` when it is built and allowed, else this module's."""
    cls = compiled("FeedbackAxes") or FeedbackAxes
    return cls(cycle_hz, max_drive_speed, max_drive_acceleration)
