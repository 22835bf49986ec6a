"""Fast path of the controller's inputs: positions and velocities from JointState CDR bytes.

The controller subscribes its two JointState topics with ``raw=True``: the executor hands over
the CDR bytes, and :meth:`JointStateDecoder.decode` reads only what the loop needs, with
precompiled ``struct`` formats: about 3 µs, where ``deserialize_message`` plus the reordering
took 22 µs per callback. Every callback holds the GIL that the controller's cycle thread waits
for when it wakes.

The fast path accepts only the common case: little-endian plain CDR (what Fast DDS and Cyclone
write on x86 and ARM), the names exactly ``names`` in that order, one position per name, and one
velocity per name or none. Anything else — another order, other or missing names, other lengths,
big-endian, truncated data — gives ``None`` and the caller deserializes the message and applies
the reference rules (``controller_node._ordered``). Tests check that both paths agree.

Layout (OMG CDR, offsets aligned relative to the end of the 4-byte encapsulation header)::

    encapsulation 00 01 00 00 | stamp.sec i32 | stamp.nanosec u32 | frame_id: u32 n, n bytes
    | name: u32 count, count × (align 4, u32 n, n bytes incl. NUL)
    | position: align 4, u32 count, align 8, count × f64 | velocity: the same | effort: the same
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

__all__ = ["JointStateDecoder"]

_CDR_LE = b"\x00\x01"
_U32 = struct.Struct("<I")


class JointStateDecoder:
    """Decoder of JointState CDR bytes for one fixed, ordered list of joint names."""

    __slots__ = ("_names", "_n", "_vec", "_name_bytes")

    def __init__(self, names: Sequence[str]) -> None:
        self._names = tuple(names)
        self._n = len(self._names)
        self._vec = struct.Struct(f"<{self._n}d")
        self._name_bytes = tuple(n.encode() + b"\x00" for n in self._names)

    def decode(self, buf: bytes) -> tuple[list[float], list[float] | None] | None:
        """``(positions, velocities)`` in name order (velocities None if empty), or None.

        None: not the fast path's case (see the module docstring); decode it the slow way.
        """
        try:
            return self._decode(buf)
        except (struct.error, IndexError):
            return None

    def _decode(self, buf: bytes) -> tuple[list[float], list[float] | None] | None:
        if buf[0:2] != _CDR_LE:
            return None
        u32 = _U32.unpack_from
        n = self._n
        o = 12  # 4 (encapsulation) + stamp (8)
        o += 4 + u32(buf, o)[0]  # frame_id
        o += -o & 3
        if u32(buf, o)[0] != n:
            return None
        o += 4
        for expected in self._name_bytes:
            o += -o & 3
            size = u32(buf, o)[0]
            o += 4
            if buf[o : o + size] != expected:
                return None
            o += size
        o += -o & 3
        if u32(buf, o)[0] != n:
            return None
        o += 4
        o += -(o - 4) & 7
        positions = list(self._vec.unpack_from(buf, o))
        o += 8 * n
        count = u32(buf, o)[0]  # o is 4-aligned here: after the doubles
        o += 4
        velocities = None
        if count == n:
            o += -(o - 4) & 7
            velocities = list(self._vec.unpack_from(buf, o))
            o += 8 * n
        elif count != 0:
            return None
        # The effort is not used, but a message cut short there is no JointState: check it.
        count = u32(buf, o)[0]
        o += 4
        if count and o + (-(o - 4) & 7) + 8 * count > len(buf):
            return None
        return positions, velocities
