"""A python-can bus between processes of one machine, over Unix sockets (ROS-free).

``can.Bus(interface="hexa_ipc", channel="demo")`` (after :func:`register`): every bus on the
same channel receives every frame another one sends, as on python-can's ``virtual`` bus, but
across processes, with no root, no kernel module and nothing on the network. It exists so that
the simulated target can run in a process of its own, as the real DSP board does, while the
ROS nodes share another (python-can's ``virtual`` bus only connects buses of one process), and so
that a passive recorder (:mod:`hexa_hil_bridge.can_tap`) can listen from a third.

Each bus listens on a ``SOCK_SEQPACKET`` socket file ``<dir>/<pid>-<n>.sock`` in the channel's
directory (``$XDG_RUNTIME_DIR`` or the temp dir, ``hexa-ipc-<channel>``) and keeps one connection
to every other socket file there (the list is refreshed every 0.2 s, so a bus that joins later is
heard within that time). A frame is one packet: timestamp (the sender's ``time.time()``, like the
``virtual`` bus), arbitration id, flags, DLC, length and data (``<dIBBB`` + data, little endian).
Connections, not datagrams: a Unix datagram socket queues at most ``net.unix.max_dgram_qlen``
packets (10 by default), a cycle and a half of this protocol's frames, whereas a connection is
bounded by its send buffer (a few hundred frames). A receiver takes what is waiting on all its
connections at once and hands it out in timestamp order. A peer that has gone away (refused or
hung up) is dropped; a peer that does not read (its buffer full) loses the frame, as a real bus
node with a full queue would, and :attr:`IpcBus.dropped` counts it.

Besides python-can's ``recv``/``send``, :meth:`IpcBus.recv_raw` and :meth:`IpcBus.send_raw` move
frames as plain tuples (no ``can.Message`` per frame, no ``BusABC.recv`` wrapper): the host
cycle's fast path. Both APIs share one queue and may be mixed. :meth:`IpcBus.send_raw_many`
sends a cycle's frames at once.

System calls: on Linux a connection is read with ``recvmmsg`` (through ctypes), which takes
every packet waiting in one call; a call that returns fewer packets than asked for means the
queue is empty, so no extra call ends in EAGAIN. Elsewhere (or with ``HEXA_IPC_MMSG=0``) one
``recv`` per packet, until EAGAIN. The frames are the same either way. (``sendmmsg`` was tried
for the sending side: no faster than a ``send`` per packet for a cycle's two or three frames.)
"""

from __future__ import annotations

import collections
import ctypes
import errno
import itertools
import math
import operator
import os
import select
import socket
import struct
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import can

from .backends import register_backend
from .compiled import compiled

INTERFACE = "hexa_ipc"

#: timestamp, arbitration id, flags (extended, remote, error, fd, brs, esi), dlc, length
_HEAD = struct.Struct("<dIBBB")
_EXTENDED, _REMOTE, _ERROR, _FD, _BRS, _ESI = 1, 2, 4, 8, 16, 32
_REFRESH_S = 0.2
_SNDBUF = 1 << 20  #: asked per connection (the kernel caps it at 2 x wmem_max)
_counter = itertools.count()
_STAMP_KEY = operator.itemgetter(0)

#: a received frame as :meth:`IpcBus.recv_raw` gives it:
#: (timestamp, arbitration_id, data, is_error, flags, dlc); flags as in the packet
RawFrame = tuple[float, int, bytes, bool, int, int]

_SLOT = _HEAD.size + 64  #: bytes read per packet (the largest: a CAN FD frame)
_MMSG_VLEN = 64  #: packets one recvmmsg call moves at most
_AGAIN = (errno.EAGAIN, errno.EWOULDBLOCK, errno.EINTR)


class _Iovec(ctypes.Structure):
    _fields_ = [("iov_base", ctypes.c_void_p), ("iov_len", ctypes.c_size_t)]


class _Msghdr(ctypes.Structure):
    _fields_ = [
        ("msg_name", ctypes.c_void_p),
        ("msg_namelen", ctypes.c_uint32),
        ("msg_iov", ctypes.POINTER(_Iovec)),
        ("msg_iovlen", ctypes.c_size_t),
        ("msg_control", ctypes.c_void_p),
        ("msg_controllen", ctypes.c_size_t),
        ("msg_flags", ctypes.c_int),
    ]


class _Mmsghdr(ctypes.Structure):
    _fields_ = [("msg_hdr", _Msghdr), ("msg_len", ctypes.c_uint)]


def _mmsg_call() -> Any:
    """libc's recvmmsg through ctypes, or None (not Linux, not found, switched off)."""
    if not sys.platform.startswith("linux") or os.environ.get("HEXA_IPC_MMSG", "1") == "0":
        return None
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        recv = libc.recvmmsg
    except (OSError, AttributeError):
        return None
    recv.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_uint, ctypes.c_int, ctypes.c_void_p]
    recv.restype = ctypes.c_int
    return recv


_MMSG = _mmsg_call()


def _take_call() -> Any:
    """The compiled receive path (``_fastbridge.take_packets``: :meth:`IpcBus._take_mmsg` in C,
    the same frames), or None: no recvmmsg, not built, or ``HEXA_BRIDGE_PURE=1``."""
    return compiled("take_packets") if _MMSG is not None else None


_TAKE = _take_call()


class _MmsgBuffers:
    """``_MMSG_VLEN`` receive slots of ``_SLOT`` bytes with their headers, for one bus (the bus
    is read by one thread at a time, as python-can buses are)."""

    def __init__(self) -> None:
        assert _MMSG is not None
        self.recvmmsg = _MMSG
        self.buf = ctypes.create_string_buffer(_MMSG_VLEN * _SLOT)
        self.view = memoryview(self.buf).cast("B")
        self.iovs = (_Iovec * _MMSG_VLEN)()
        self.hdrs = (_Mmsghdr * _MMSG_VLEN)()
        base = ctypes.addressof(self.buf)
        for i in range(_MMSG_VLEN):
            self.iovs[i].iov_base = base + i * _SLOT
            self.iovs[i].iov_len = _SLOT
            self.hdrs[i].msg_hdr.msg_iov = ctypes.pointer(self.iovs[i])
            self.hdrs[i].msg_hdr.msg_iovlen = 1
        self.lens = memoryview(self.hdrs).cast("B")  #: the headers' bytes (msg_len of each)
        pad = _Mmsghdr.msg_len.offset
        tail = ctypes.sizeof(_Mmsghdr) - pad - 4
        #: per packet count k: the Struct of the first k msg_len values in ``lens``
        self.len_structs = [
            struct.Struct("=" + f"{pad}xI{tail}x" * k) for k in range(_MMSG_VLEN + 1)
        ]


#: per data length n: the whole packet (header and data) as one Struct
_PACKETS = tuple(struct.Struct(f"<dIBBB{n}s") for n in range(65))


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
        self.path = self.directory / f"{os.getpid()}-{next(_counter)}.sock"
        self._listener = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        # Bound under a name peers ignore, listening, then renamed: a peer never finds the
        # file before it accepts connections (it would take it for a stale one).
        staging = self.path.with_suffix(".new")
        for attempt in range(3):  # the last bus leaving removes the directory (shutdown)
            self.directory.mkdir(mode=0o700, parents=True, exist_ok=True)
            try:
                self._listener.bind(str(staging))
                break
            except FileNotFoundError:
                if attempt == 2:
                    raise
        self._listener.listen(64)
        os.rename(staging, self.path)
        self._listener.setblocking(False)
        self._poll = select.poll()
        self._poll.register(self._listener.fileno(), select.POLLIN)
        self._inbound: dict[int, socket.socket] = {}  #: fd -> accepted connection
        self._pending: collections.deque[RawFrame] = collections.deque()
        self.receive_own_messages = receive_own_messages
        self.channel_info = f"hexa_ipc {channel}"
        self.dropped = 0  #: frames a peer had no room for
        self._out: dict[str, socket.socket] = {}  #: peer path -> connection
        self._refused: set[str] = set()  #: stale socket files (their process has gone)
        self._peers_at = 0.0
        #: recvmmsg buffers (None: one recv per packet, see the module docstring)
        self._mm = _MmsgBuffers() if _MMSG is not None else None
        self._take_c = _TAKE  #: the compiled _take_mmsg, or None
        super().__init__(channel=channel, **kwargs)

    @property
    def peers(self) -> list[str]:
        """The socket files this bus sends to."""
        return list(self._out)

    def _refresh(self) -> None:
        now = time.monotonic()
        if now - self._peers_at <= _REFRESH_S:
            return
        self._peers_at = now
        own = str(self.path)
        base = str(self.directory)
        try:
            names = os.listdir(base)
        except FileNotFoundError:
            names = []
        found = {os.path.join(base, n) for n in names if n.endswith(".sock")}
        if not self.receive_own_messages:
            found.discard(own)
        for path in list(self._out):
            if path not in found:
                self._close_out(path)
        for path in found - self._out.keys() - self._refused:
            conn = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
            conn.setblocking(False)  # a peer whose backlog is full must not stall this cycle
            try:
                conn.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, _SNDBUF)
                conn.connect(path)
            except BlockingIOError:  # its backlog is full: try again at the next refresh
                conn.close()
                continue
            except OSError:  # refused (its process has gone), or vanished meanwhile
                conn.close()
                self._refused.add(path)
                continue
            self._out[path] = conn
        self._refused &= found

    def _close_out(self, path: str) -> None:
        conn = self._out.pop(path, None)
        if conn is not None:
            conn.close()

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
        self._send_frame(
            _HEAD.pack(time.time(), msg.arbitration_id, flags, msg.dlc, len(data)) + data
        )

    def send_raw(self, arbitration_id: int, data: bytes) -> None:
        """Send a classic data frame with a standard id: the same packet as
        ``send(can.Message(arbitration_id=..., data=..., is_extended_id=False))``."""
        n = len(data)
        self._send_frame(_HEAD.pack(time.time(), arbitration_id, 0, n, n) + data)

    def send_raw_many(self, frames: Sequence[tuple[int, bytes]]) -> list[int]:
        """:meth:`send_raw` of each ``(arbitration_id, data)``, in order, each packet stamped
        with its own ``time.time()``, with one peer refresh for all. Returns the indices of the
        frames that failed with a send error (``send_raw`` would have raised
        ``CanOperationError``; that peer misses the frame, the others still get it). A peer
        without room loses the frame (:attr:`dropped`), one that has gone is dropped."""
        pack, now = _HEAD.pack, time.time
        packets = [pack(now(), arb, 0, len(data), len(data)) + data for arb, data in frames]
        return sorted(self._send_packets(packets))

    def _send_frame(self, frame: bytes) -> None:
        failed = self._send_packets([frame])
        if failed:
            path, exc = failed[0]
            raise can.CanOperationError(f"hexa_ipc send to {path}: {exc}") from exc

    def _send_packets(self, packets: list[bytes]) -> dict[int, tuple[str, OSError]]:
        """Every packet to every peer; the send errors by packet index (peer, error)."""
        self._refresh()
        failed: dict[int, tuple[str, OSError]] = {}
        for path, conn in list(self._out.items()):
            send = conn.send
            for i, frame in enumerate(packets):
                try:
                    send(frame)
                except BlockingIOError:
                    self.dropped += 1
                except (BrokenPipeError, ConnectionResetError, ConnectionRefusedError):
                    self._close_out(path)  # the peer has gone; the file goes with its shutdown
                    break
                except OSError as exc:
                    if exc.errno in (errno.ENOBUFS, errno.EAGAIN):
                        self.dropped += 1
                    else:
                        failed.setdefault(i, (path, exc))
        return failed

    def _take(self, wait_ms: int) -> None:
        """Accept new connections and read every packet waiting, in timestamp order."""
        batch: list[RawFrame] = []
        unpack = _HEAD.unpack_from
        head = _HEAD.size
        ready: list[int] = []
        for fd, _events in self._poll.poll(wait_ms):
            if fd != self._listener.fileno():
                ready.append(fd)
                continue
            while True:  # new peers: read them at once too (their first frames may be there)
                try:
                    conn, _ = self._listener.accept()
                except (BlockingIOError, InterruptedError):
                    break
                conn.setblocking(False)
                self._inbound[conn.fileno()] = conn
                self._poll.register(conn.fileno(), select.POLLIN)
                ready.append(conn.fileno())
        mm, take = self._mm, self._take_c
        for fd in ready:
            conn = self._inbound[fd]
            if mm is not None:
                alive = take(fd, batch) if take is not None else self._take_mmsg(fd, mm, batch)
                if not alive:  # the peer closed its end
                    self._poll.unregister(fd)
                    del self._inbound[fd]
                    conn.close()
                continue
            while True:
                try:
                    frame = conn.recv(_HEAD.size + 64)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    frame = b""
                if not frame:  # the peer closed its end
                    self._poll.unregister(fd)
                    del self._inbound[fd]
                    conn.close()
                    break
                stamp, arb, flags, dlc, n = unpack(frame)
                batch.append((stamp, arb, frame[head : head + n], bool(flags & _ERROR), flags, dlc))
        if len(batch) > 1:
            batch.sort(key=_STAMP_KEY)
        self._pending.extend(batch)

    @staticmethod
    def _take_mmsg(fd: int, mm: _MmsgBuffers, batch: list[RawFrame]) -> bool:
        """Every packet waiting on connection ``fd`` into ``batch`` (the frames ``recv`` would
        give, one ``recvmmsg`` per ``_MMSG_VLEN`` packets); False once the peer has closed."""
        recvmmsg, hdrs, view = mm.recvmmsg, mm.hdrs, mm.view
        head, packets, append = _HEAD.size, _PACKETS, batch.append
        while True:
            got = recvmmsg(fd, hdrs, _MMSG_VLEN, socket.MSG_DONTWAIT, None)
            if got < 0:
                return ctypes.get_errno() in _AGAIN  # else (reset, ...): as a closed peer
            off = 0
            for size in mm.len_structs[got].unpack_from(mm.lens):
                if not size:  # the peer closed its end (the rest of the slots are EOF too)
                    return False
                n = view[off + head - 1] if size >= head else 0
                if size >= head + n:  # the packet as it should be: one unpack
                    stamp, arb, flags, dlc, n, data = packets[n].unpack_from(view, off)
                else:  # cut short: what recv's path does with it (raises if no header)
                    frame = bytes(view[off : off + size])
                    stamp, arb, flags, dlc, n = _HEAD.unpack_from(frame)
                    data = frame[head : head + n]
                append((stamp, arb, data, bool(flags & _ERROR), flags, dlc))
                off += _SLOT
            if got < _MMSG_VLEN:  # a short count: nothing more was waiting
                return True

    def raw_message(self, raw: RawFrame) -> can.Message:
        """The ``can.Message`` of a frame from :meth:`recv_raw` (what ``recv`` returns)."""
        stamp, arb, data, _err, flags, dlc = raw
        return can.Message(
            timestamp=stamp,
            arbitration_id=arb,
            is_extended_id=bool(flags & _EXTENDED),
            is_remote_frame=bool(flags & _REMOTE),
            is_error_frame=bool(flags & _ERROR),
            is_fd=bool(flags & _FD),
            bitrate_switch=bool(flags & _BRS),
            error_state_indicator=bool(flags & _ESI),
            dlc=dlc,
            data=data,
            channel=self.channel_info,
            is_rx=True,
        )

    def recv_raw(self, limit: int = 256, timeout: float = 0.0) -> list[RawFrame]:
        """Every frame waiting now, oldest first, at most ``limit`` (the rest stay queued for
        the next call): the frames ``recv(0.0)`` would return one by one, as :data:`RawFrame`
        tuples. Filters set on the bus apply as in ``recv``. With nothing queued, it waits up
        to ``timeout`` s for frames to arrive (0: no wait)."""
        self._take(0 if self._pending or timeout <= 0 else math.ceil(timeout * 1000.0))
        pending = self._pending
        n = min(limit, len(pending))
        if n == len(pending):
            out = list(pending)
            pending.clear()
        else:
            pop = pending.popleft
            out = [pop() for _ in range(n)]
        if self._filters is not None:
            match = self._matches_filters
            out = [f for f in out if match(self.raw_message(f))]
        return out

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if not self._pending:
            wait_ms = -1 if timeout is None else max(0, math.ceil(timeout * 1000.0))
            self._take(wait_ms)
        if self._pending:
            return self.raw_message(self._pending.popleft()), False
        return None, False  # python-can's recv calls again while its timeout lasts

    def shutdown(self) -> None:
        super().shutdown()
        for path in list(self._out):
            self._close_out(path)
        for conn in self._inbound.values():
            conn.close()
        self._inbound.clear()
        self._listener.close()
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass
        try:
            self.directory.rmdir()  # the last bus of the channel takes its directory along
        except OSError:
            pass


def register() -> None:
    """Make ``interface="hexa_ipc"`` known to :func:`can.Bus` in this process."""
    register_backend(INTERFACE, __name__, "IpcBus")
