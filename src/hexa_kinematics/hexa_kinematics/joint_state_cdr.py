"""JointState to CDR bytes without rclpy's message conversion (ROS-free, pure ``struct``).

The suite's three 500 Hz streams (setpoints, drive states, commands) are JointStates with the
six drive names. rclpy's ``publish(msg)`` converts the Python message to C first. That costs
about 25 µs of the 40 µs a publish takes here, all of it holding the GIL.
``Publisher.publish(bytes)`` sends serialized bytes as they are (about 15 µs), and
:class:`JointStateEncoder` builds those bytes in a few µs.

The layout is plain little-endian CDR (encapsulation ``00 01 00 00``), aligned relative to the
end of the encapsulation header, with zero padding and nothing after the last field. It is what
``deserialize_message`` and rosbags' strict CDR reader accept. rclpy's own ``serialize_message``
leaves uninitialised padding and trailing bytes, which rosbags rejects.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

__all__ = ["JointStateEncoder"]

_HEADER = struct.Struct("<4siI")  # encapsulation, stamp.sec, stamp.nanosec
_U32 = struct.Struct("<I")


class JointStateEncoder:
    """CDR bytes of sensor_msgs/JointState for one fixed list of joint names and frame_id."""

    __slots__ = ("_mid", "_end")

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

    def encode(
        self,
        stamp_ns: int,
        position: Sequence[float] = (),
        velocity: Sequence[float] = (),
        effort: Sequence[float] = (),
    ) -> bytes:
        """The message with header stamp ``stamp_ns`` (ns since the epoch) and the arrays."""
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        parts = [_HEADER.pack(b"\x00\x01\x00\x00", sec, nsec), self._mid]
        r = self._end
        for values in (position, velocity, effort):
            pad = -r % 4
            n = len(values)
            parts.append(b"\x00" * pad + _U32.pack(n))
            r += pad + 4
            if n:
                pad = -r % 8
                parts.append(b"\x00" * pad + struct.pack(f"<{n}d", *values))
                r += pad + 8 * n
        return b"".join(parts)
