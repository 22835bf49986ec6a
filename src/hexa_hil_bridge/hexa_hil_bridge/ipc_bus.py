"""A python-can bus between processes of one machine, over Unix datagram sockets (ROS-free).

``can.Bus(interface="hexa_ipc", channel="demo")`` (after :func:`register`): every bus on the
same channel receives every frame another one sends, as on python-can's ``virtual`` bus, but
across processes, with no root, no kernel module and nothing on the network. It exists so that
the simulated target can run in a process of its own, as the real DSP board does, while the
ROS nodes share another: python-can's ``virtual`` bus only connects buses of one process.

Each bus binds a socket file ``<dir>/<pid>-<n>.sock`` in the channel's directory
(``$XDG_RUNTIME_DIR`` or the temp dir, ``hexa-ipc-<channel>``) and sends each frame to every
other socket file there (the list is refreshed every 0.2 s, so a bus that joins later is heard
within that time). A frame is one datagram: timestamp (the sender's ``time.time()``, like the
``virtual`` bus), arbitration id, flags, DLC and data. A peer that has gone away (its socket
refuses) is dropped from the list; a full peer (its receive buffer, about 200 kB) loses the
frame, as a real bus node with a full queue would, and :attr:`IpcBus.dropped` counts it.
"""

from __future__ import annotations

import errno
import itertools
import os
import socket
import struct
import tempfile
import time
from pathlib import Path
from typing import Any

import can

from .backends import register_backend

INTERFACE = "hexa_ipc"

#: timestamp, arbitration id, flags (extended, remote, error, fd, brs, esi), dlc, length
_HEAD = struct.Struct("<dIBBB")
_EXTENDED, _REMOTE, _ERROR, _FD, _BRS, _ESI = 1, 2, 4, 8, 16, 32
_REFRESH_S = 0.2
_counter = itertools.count()


def channel_dir(channel: str) -> Path:
    """The directory holding the socket files of ``channel``."""
    if not channel or "/" in channel or channel in (".", ".."):
        raise ValueError(f"hexa_ipc channel must be a plain name, got {channel!r}")
    base = os.environ.get("XDG_RUNTIME_DIR") or tempfile.gettempdir()
    return Path(base) / f"hexa-ipc-{channel}"


class IpcBus(can.BusABC):
    """One node on a ``hexa_ipc`` channel (see the module docstring)."""

    def __init__(
        self, channel: str = "hexa", receive_own_messages: bool = False, **kwargs: Any
    ) -> None:
        self.directory = channel_dir(str(channel))
        self.directory.mkdir(mode=0o700, parents=True, exist_ok=True)
        self.path = self.directory / f"{os.getpid()}-{next(_counter)}.sock"
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self._sock.bind(str(self.path))
        self._out = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self._out.setblocking(False)
        self.receive_own_messages = receive_own_messages
        self.channel_info = f"hexa_ipc {channel}"
        self.dropped = 0
        self._peers: list[str] = []
        self._peers_at = 0.0
        super().__init__(channel=channel, **kwargs)

    def _refresh(self) -> list[str]:
        now = time.monotonic()
        if now - self._peers_at > _REFRESH_S:
            own = str(self.path)
            self._peers = [
                str(p)
                for p in self.directory.glob("*.sock")
                if self.receive_own_messages or str(p) != own
            ]
            self._peers_at = now
        return self._peers

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        flags = (
            (_EXTENDED if msg.is_extended_id else 0)
            | (_REMOTE if msg.is_remote_frame else 0)
            | (_ERROR if msg.is_error_frame else 0)
            | (_FD if msg.is_fd else 0)
            | (_BRS if msg.bitrate_switch else 0)
            | (_ESI if msg.error_state_indicator else 0)
        )
        data = bytes(msg.data)
        frame = _HEAD.pack(time.time(), msg.arbitration_id, flags, msg.dlc, len(data)) + data
        gone = []
        for peer in self._refresh():
            try:
                self._out.sendto(frame, peer)
            except (FileNotFoundError, ConnectionRefusedError):
                gone.append(peer)
            except BlockingIOError:
                self.dropped += 1
            except OSError as exc:
                if exc.errno in (errno.ENOBUFS, errno.EAGAIN):
                    self.dropped += 1
                else:
                    raise can.CanOperationError(f"hexa_ipc send to {peer}: {exc}") from exc
        if gone:
            self._peers = [p for p in self._peers if p not in gone]

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        self._sock.settimeout(timeout)
        try:
            frame = self._sock.recv(_HEAD.size + 64)
        except (TimeoutError, BlockingIOError):  # timeout 0: non-blocking, nothing there
            return None, False
        stamp, arb, flags, dlc, n = _HEAD.unpack_from(frame)
        msg = can.Message(
            timestamp=stamp,
            arbitration_id=arb,
            is_extended_id=bool(flags & _EXTENDED),
            is_remote_frame=bool(flags & _REMOTE),
            is_error_frame=bool(flags & _ERROR),
            is_fd=bool(flags & _FD),
            bitrate_switch=bool(flags & _BRS),
            error_state_indicator=bool(flags & _ESI),
            dlc=dlc,
            data=frame[_HEAD.size : _HEAD.size + n],
            channel=self.channel_info,
            is_rx=True,
        )
        return msg, False

    def shutdown(self) -> None:
        super().shutdown()
        for s in (self._sock, self._out):
            s.close()
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass


def register() -> None:
    """Make ``interface="hexa_ipc"`` known to :func:`can.Bus` in this process."""
    register_backend(INTERFACE, __name__, "IpcBus")
