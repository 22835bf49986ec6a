"""The bridge's own CAN recording, without ROS: every frame sent and received, into MCAP.

Frames are written as hexa_msgs_py/CanFrame (header stamp = the bus/kernel timestamp, header
frame_id = the CAN channel the recorder is given, as ROS 2 socketcan drivers do) on
``/hexa/can/rx`` and ``/hexa/can/tx``. :func:`canframe_cdr` encodes them directly to CDR with
``struct`` (exactly the bytes rmw would put on the wire; rclpy's ``serialize_message`` in these
wheels can add stray bytes at the end, which strict readers such as rosbags reject).
:class:`CanRecorder` takes frames from the CAN threads with a cheap, lock-free append and writes
them from a thread of its own, so chunk compression never runs in the receive or cycle thread.
"""

from __future__ import annotations

import collections
import hashlib
import struct
import threading
import time
from collections.abc import Mapping
from pathlib import Path

from .mcap_writer import McapBagWriter, RecorderError

TOPIC_RX = "/hexa/can/rx"
TOPIC_TX = "/hexa/can/tx"
CANFRAME_TYPE = "hexa_msgs_py/msg/CanFrame"
_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian


def _pad(n: int, align: int) -> int:
    return (-n) % align


def canframe_cdr(
    stamp_ns: int,
    arbitration_id: int,
    data: bytes,
    *,
    is_rx: bool,
    is_extended: bool = False,
    is_rtr: bool = False,
    is_error: bool = False,
    is_fd: bool = False,
    frame_id: str = "",
) -> bytes:
    """CDR bytes of a hexa_msgs_py/CanFrame (field order of CanFrame.msg).

    ``frame_id`` goes into header.frame_id (the CAN channel); empty by default, as in the
    lockstep rig's golden bags.
    """
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    fid = frame_id.encode() + b"\x00"
    out = bytearray(struct.pack("<iII", sec, nsec, len(fid)))
    out += fid
    out += b"\x00" * _pad(len(out), 4)
    out += struct.pack(
        "<I6B", arbitration_id, is_rtr, is_extended, is_error, is_rx, is_fd, len(data)
    )
    out += b"\x00" * _pad(len(out), 4)
    out += struct.pack("<I", len(data)) + bytes(data)
    return _ENCAPSULATION + bytes(out)


def dbc_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class CanRecorder:
    """Queue CAN frames from any thread; a writer thread puts them into an MCAP file."""

    def __init__(
        self,
        directory: str | Path,
        run_metadata: Mapping[str, str],
        *,
        stem: str = "hexa_can",
        max_bytes: int = 0,
        max_seconds: float = 0.0,
        frame_id: str = "",
    ) -> None:
        self.frame_id = frame_id  #: header.frame_id of every recorded frame (the CAN channel)
        self.writer = McapBagWriter(
            directory, stem, max_bytes=max_bytes, max_seconds=max_seconds, run_metadata=run_metadata
        )
        self.writer.add_topic(TOPIC_RX, CANFRAME_TYPE)
        self.writer.add_topic(TOPIC_TX, CANFRAME_TYPE)
        self.writer.start()  # an unwritable path is reported now, before any frame
        self.error: str | None = None
        self.written = 0
        self._queue: collections.deque[tuple[str, bytes, int, int]] = collections.deque()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="can_record", daemon=True)
        self._thread.start()

    def add(
        self,
        arbitration_id: int,
        data: bytes,
        bus_time: float,
        *,
        is_rx: bool,
        is_extended: bool = False,
        is_rtr: bool = False,
        is_error: bool = False,
        is_fd: bool = False,
    ) -> None:
        """One frame (bus_time: s since the epoch). Called from the CAN threads: cheap."""
        stamp = int(bus_time * 1e9)
        cdr = canframe_cdr(
            stamp,
            arbitration_id,
            data,
            is_rx=is_rx,
            is_extended=is_extended,
            is_rtr=is_rtr,
            is_error=is_error,
            is_fd=is_fd,
            frame_id=self.frame_id,
        )
        self._queue.append((TOPIC_RX if is_rx else TOPIC_TX, cdr, time.time_ns(), stamp))

    def _drain(self) -> None:
        q = self._queue
        while q:
            topic, cdr, log_ns, pub_ns = q.popleft()
            try:
                self.writer.write(topic, cdr, log_ns, pub_ns)
                self.written += 1
            except RecorderError as exc:
                self.error = str(exc)  # the writer has stopped; later writes are dropped
        try:
            self.writer.poll()
        except RecorderError as exc:
            self.error = str(exc)

    def _run(self) -> None:
        while not self._stop.wait(0.05):
            self._drain()
        self._drain()

    @property
    def dropped(self) -> int:
        return self.writer.dropped

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        try:
            self.writer.close()
        except RecorderError as exc:
            self.error = str(exc)
