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

The modules (their public names are re-exported here): :mod:`.messages` (the message types and
the codec's errors), :mod:`.checks` (constants and ids, the DBC, CRC, counters, units) and two
codecs with identical results (the tests prove it byte for byte): :mod:`.codec`
(:func:`encode` / :func:`decode`, precompiled ``struct``/int arithmetic for the 500 Hz loop) and
:mod:`.cantools_ref`, the reference through cantools and the DBC.

Encoding rounds each value to its signal's scale exactly like cantools does
(``round(value / scale)``, ties to even); a value whose raw integer does not fit the signal, a
non-finite value, or an enum/counter out of range raises :class:`RangeError`. Decoding raises
only :class:`ProtocolError` subclasses for malformed input.
"""

from __future__ import annotations

from .checks import (
    COUNTS_PER_REV,
    CYCLE_HZ,
    HOST_IDS,
    ID_COMMAND,
    ID_EFFORT,
    ID_FEEDBACK,
    ID_HEARTBEAT,
    ID_STATUS,
    TARGET_IDS,
    PositionUnwrapper,
    counter_ok,
    counts_to_rad,
    crc8,
    dbc_path,
    frame_crc,
    load_database,
    next_counter,
    rad_to_counts,
    wrap_position,
)
from .codec import (
    decode,
    encode,
    encode_command,
    encode_feedback,
    encode_heartbeat,
    feedback_fields,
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
    ProtocolError,
    RangeError,
    State,
    Status,
    UnknownIdError,
)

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
    "feedback_fields",
    "frame_crc",
    "load_database",
    "next_counter",
    "rad_to_counts",
    "wrap_position",
]
