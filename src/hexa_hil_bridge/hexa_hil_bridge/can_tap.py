"""``can_tap``: a passive listener that records every frame on a CAN bus into MCAP (ROS-free).

::

    can_tap --interface hexa_ipc --channel hexa_demo --path bags [--stem hexa_can]
            [--max-bytes N] [--max-seconds S] [--duration S]

It is one more node on the bus that never sends: on SocketCAN another raw socket (the kernel
delivers every frame of ``vcan0``/``can0`` to it), on ``hexa_ipc`` another endpoint that the
senders fan their frames out to. So it records a real board's bus as well as the simulated
target's, with the bus timestamps, in a process of its own: the control process does no recording
work. The file is the bridge's CAN recording format (:mod:`hexa_recording.can_record`):
hexa_msgs_py/CanFrame on ``/hexa/can/tx`` (frames with a host id, as the host sent them) and
``/hexa/can/rx`` (everything else: target frames, error frames, foreign ids), header.frame_id =
the channel. It prints ``can_tap: recording ...`` once the bus is open and a one-line summary
when SIGINT/SIGTERM (or ``--duration``) ends it; exit status 0, 2 when the bus or the file cannot
be opened, 1 when the recording failed on the way.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import Any

import can

from hexa_recording.can_record import CanRecorder, dbc_sha256
from hexa_recording.mcap_writer import RecorderError
from hexa_recording.run_metadata import mechanism_metadata

from . import __version__
from . import protocol as p
from .ipc_bus import _EXTENDED, _FD, _REMOTE
from .ipc_bus import INTERFACE as IPC_INTERFACE
from .ipc_bus import register as register_ipc


class CanTap:
    """Records every frame received on ``bus`` into ``recorder`` until :meth:`stop`."""

    def __init__(self, bus: can.BusABC, recorder: CanRecorder) -> None:
        self.bus, self.recorder = bus, recorder
        self.frames = 0
        self.tx_frames = 0  #: frames with a host id (heartbeat, commands)
        self.first: float | None = None
        self.last: float | None = None
        self._stop = threading.Event()

    def stop(self) -> None:
        self._stop.set()

    def run(self, duration: float = 0.0) -> None:
        end = time.monotonic() + duration if duration > 0 else None
        raw = getattr(self.bus, "recv_raw", None)
        while not self._stop.is_set():
            if end is not None and time.monotonic() >= end:
                break
            if raw is not None:  # hexa_ipc: every waiting frame at once, no can.Message
                self._add_raw(raw(4096, 0.1))
                continue
            msg = self.bus.recv(0.1)
            if msg is not None:
                self._add_message(msg)
        self._drain(raw)

    def _drain(self, raw: Any) -> None:
        """What is still queued when the run ends (the senders may stop after the tap)."""
        if raw is not None:
            self._add_raw(raw(1 << 20, 0.0))
            return
        while (msg := self.bus.recv(0.0)) is not None:
            self._add_message(msg)

    def _add_raw(self, frames: list[Any]) -> None:
        for stamp, arb, data, is_error, flags, _dlc in frames:
            self._add(arb, data, stamp, is_error, bool(flags & _EXTENDED),
                      bool(flags & _REMOTE), bool(flags & _FD))  # fmt: skip

    def _add_message(self, msg: can.Message) -> None:
        self._add(
            msg.arbitration_id, bytes(msg.data), msg.timestamp, msg.is_error_frame,
            msg.is_extended_id, msg.is_remote_frame, msg.is_fd,
        )  # fmt: skip

    def _add(
        self, arb: int, data: bytes, stamp: float, is_error: bool, is_extended: bool,
        is_rtr: bool, is_fd: bool,
    ) -> None:  # fmt: skip
        is_tx = arb in p.HOST_IDS and not is_error
        self.recorder.add(
            arb, data, stamp, is_rx=not is_tx, is_extended=is_extended, is_rtr=is_rtr,
            is_error=is_error, is_fd=is_fd,
        )  # fmt: skip
        self.frames += 1
        self.tx_frames += is_tx
        if self.first is None:
            self.first = stamp
        self.last = stamp

    def summary(self) -> str:
        span = (self.last - self.first) if self.first is not None and self.last else 0.0
        rec = self.recorder
        return (
            f"can_tap: {self.frames} frames ({self.tx_frames} from the host) over {span:.1f} s "
            f"recorded into {rec.writer.current_file}; written {rec.written}, dropped {rec.dropped}"
        )


def run_metadata(interface: str, channel: str) -> tuple[dict[str, str], list[str]]:
    """The ``hexa`` metadata of a tap's recording, and warnings (metadata never stops it)."""
    mechanism, warnings = mechanism_metadata()
    meta = {
        "node": "can_tap",
        "protocol_version": str(p.PROTOCOL_VERSION),
        "dbc_sha256": dbc_sha256(p.dbc_path()),
        "hexa_hil_bridge_version": __version__,
        "interface": interface,
        "channel": channel,
        **mechanism,
    }
    return meta, warnings


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="can_tap", description=__doc__.split("\n\n")[0])
    ap.add_argument("--interface", default="socketcan", help="python-can interface (socketcan)")
    ap.add_argument("--channel", default="vcan0", help="CAN channel (vcan0, can0, a hexa_ipc name)")
    ap.add_argument("--path", type=Path, default=Path("bags"), help="directory of the recording")
    ap.add_argument("--stem", default="hexa_can", help="file name stem (<stem>_<index>.mcap)")
    ap.add_argument("--max-bytes", type=int, default=0, help="rotate at this size (0: never)")
    ap.add_argument("--max-seconds", type=float, default=0.0, help="rotate after (0: never)")
    ap.add_argument("--duration", type=float, default=0.0, help="seconds; 0 = until SIGINT/TERM")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    a = _parser().parse_args(argv)
    if a.max_bytes < 0 or a.max_seconds < 0 or a.duration < 0:
        print("can_tap: --max-bytes, --max-seconds and --duration must be >= 0", file=sys.stderr)
        return 2
    if a.interface == IPC_INTERFACE:
        register_ipc()
    meta, warnings = run_metadata(a.interface, a.channel)
    for w in warnings:
        print(f"can_tap: warning: {w}", file=sys.stderr)
    try:
        recorder = CanRecorder(
            a.path, meta, stem=a.stem, max_bytes=a.max_bytes, max_seconds=a.max_seconds,
            frame_id=a.channel,
        )  # fmt: skip
    except (RecorderError, OSError, ValueError) as exc:
        print(f"can_tap: cannot record into {a.path}: {exc}", file=sys.stderr)
        return 2
    kwargs: dict[str, Any] = {"interface": a.interface, "channel": a.channel}
    if a.interface == "socketcan":
        kwargs["receive_own_messages"] = False
    try:
        bus = can.Bus(**kwargs)
    except (can.CanError, OSError, ValueError, ImportError) as exc:
        recorder.close()
        print(f"can_tap: cannot open {a.interface} {a.channel}: {exc}", file=sys.stderr)
        return 2
    tap = CanTap(bus, recorder)

    def _on_signal(signum: int, frame: FrameType | None) -> None:
        tap.stop()

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, _on_signal)
    for notice in recorder.writer.notices:  # recovered files, existing files kept
        print(f"can_tap: {notice}", file=sys.stderr)
    print(f"can_tap: recording {a.interface} {a.channel} into {recorder.writer.current_file}",
          flush=True)  # fmt: skip
    try:
        tap.run(a.duration)
    finally:
        bus.shutdown()
        recorder.close()
    print(tap.summary(), flush=True)
    if recorder.error:
        print(f"can_tap: recording failed: {recorder.error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
