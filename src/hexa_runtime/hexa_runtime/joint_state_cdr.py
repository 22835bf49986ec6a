"""JointState to and from CDR bytes without rclpy's message conversion (ROS-free, ``struct``).

The suite's three 500 Hz streams (setpoints, drive states, commands) are JointStates with the
six drive names. rclpy's ``publish(msg)`` converts the Python message to C first. That costs
about 25 µs of the 40 µs a publish takes here, all of it holding the GIL.
``Publisher.publish(bytes)`` sends serialized bytes as they are (about 15 µs), and
:class:`JointStateEncoder` builds those bytes in a few µs.

The layout is plain little-endian CDR (encapsulation ``00 01 00 00``), aligned relative to the
end of the encapsulation header, with zero padding and nothing after the last field. It is what
``deserialize_message`` and rosbags' strict CDR reader accept. rclpy's own ``serialize_message``
leaves uninitialised padding and trailing bytes, which rosbags rejects.

:class:`JointStateDecoder` is the controller's fast input path: it subscribes its two JointState
topics with ``raw=True``, and the decoder reads only what the loop needs, with precompiled
``struct`` formats: about 3 µs, where ``deserialize_message`` plus the reordering took 22 µs per
callback. Every callback holds the GIL that the controller's cycle thread waits for when it
wakes. It accepts only the common case: little-endian plain CDR (what Fast DDS and Cyclone write
on x86 and ARM), the names exactly ``names`` in that order, one position per name, and one
velocity per name or none. Anything else (another order, other or missing names, other lengths,
big-endian, truncated data) gives ``None``, and the caller deserializes the message and applies
the reference rules (``hexa_controller.controller_node._ordered``). Tests check that both paths
agree.

Layout (OMG CDR, offsets aligned relative to the end of the 4-byte encapsulation header)::

    encapsulation 00 01 00 00 | stamp.sec i32 | stamp.nanosec u32 | frame_id: u32 n, n bytes
    | name: u32 count, count × (align 4, u32 n, n bytes incl. NUL)
    | position: align 4, u32 count, align 8, count × f64 | velocity: the same | effort: the same
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

__all__ = ["JointStateDecoder", "JointStateEncoder"]

_HEADER = struct.Struct("<4siI")  # encapsulation, stamp.sec, stamp.nanosec
_U32 = struct.Struct("<I")
_CDR_LE = b"\x00\x01"


class JointStateEncoder:
    """CDR bytes of sensor_msgs/JointState for one fixed list of joint names and frame_id."""

    __slots__ = ("_mid", "_end", "_layouts")

    def __init__(self, names: Sequence[str], frame_id: str = "") -> None:
        out = bytearray()
        r = 8  # offset relative to the CDR origin (after the encapsulation): stamp is 0..8

        def put(data: bytes) -> None:
            nonlocal r
            out.extend(data)
            r += len(data)

        def align(n: int) -> None:
            put(b"\x00" * (-r % n))

        text = frame_id.encode() + b"\x00"
        put(_U32.pack(len(text)) + text)
        align(4)
        put(_U32.pack(len(names)))
        for name in names:
            align(4)
            b = name.encode() + b"\x00"
            put(_U32.pack(len(b)) + b)
        self._mid = bytes(out)
        self._end = r  # relative offset after the names
        #: (len(position), len(velocity), len(effort)) -> the Struct of the whole message
        self._layouts: dict[tuple[int, int, int], struct.Struct] = {}

    def _layout(self, key: tuple[int, int, int]) -> struct.Struct:
        """One ``struct`` format for the message with arrays of these lengths (zero padding as
        ``x``): encoding is then a single pack call."""
        fmt = ["<4siI", f"{len(self._mid)}s"]
        r = self._end
        for n in key:
            pad = -r % 4
            fmt.append(f"{pad}xI")
            r += pad + 4
            if n:
                pad = -r % 8
                fmt.append(f"{pad}x{n}d")
                r += pad + 8 * n
        layout = self._layouts[key] = struct.Struct("".join(fmt))
        return layout

    def encode(
        self,
        stamp_ns: int,
        position: Sequence[float] = (),
        velocity: Sequence[float] = (),
        effort: Sequence[float] = (),
    ) -> bytes:
        """The message with header stamp ``stamp_ns`` (ns since the epoch) and the arrays."""
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        key = (len(position), len(velocity), len(effort))
        layout = self._layouts.get(key) or self._layout(key)
        return layout.pack(
            b"\x00\x01\x00\x00", sec, nsec, self._mid,
            key[0], *position, key[1], *velocity, key[2], *effort,
        )  # fmt: skip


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
        out = self.decode_all(buf)
        return None if out is None else (out[0], out[1])

    def decode_all(
        self, buf: bytes
    ) -> tuple[list[float], list[float] | None, list[float] | None] | None:
        """``(positions, velocities, efforts)`` (velocities and efforts None if empty), or
        None as :meth:`decode`; a message with another number of efforts is not its case."""
        try:
            return self._decode(buf)
        except (struct.error, IndexError):
            return None

    def _decode(
        self, buf: bytes
    ) -> tuple[list[float], list[float] | None, list[float] | None] | None:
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
        count = u32(buf, o)[0]
        o += 4
        efforts = None
        if count == n:
            o += -(o - 4) & 7
            efforts = list(self._vec.unpack_from(buf, o))
        elif count != 0:
            return None
        return positions, velocities, efforts
