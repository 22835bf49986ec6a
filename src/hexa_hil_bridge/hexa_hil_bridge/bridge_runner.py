"""Real-time shell of :class:`BridgeCore` on a python-can bus, still without ROS.

Two threads: python-can's Notifier receives frames and hands them to the core (a complete feedback
set goes straight to ``on_state``, for the lowest latency), and a cycle thread sleeping to absolute
deadlines sends the core's frames every cycle (docs/architecture.md §3: rclpy timers drop ticks).
The cycle thread carries the heartbeat and the commands that feed the target's watchdogs (20 ms on
the real firmware), so it asks for SCHED_FIFO at ``priority`` where permitted, as the controller's
loop does (:func:`hexa_runtime.realtime.make_current_thread_realtime`; how it came out:
:attr:`BridgeRunner.scheduling`). One lock serialises every call into the core. The ``hil_bridge``
node is this plus ROS topics.

``start(threads=False)`` starts neither thread: an outside cycle (the all-in-one runner's
:class:`~hexa_runtime.host_cycle.HostCycle`, ros2_control style) then calls :meth:`read` (take
every frame waiting on the bus) and :meth:`write` (one cycle of the core) itself, in its order.

A bus with a raw API (``recv_raw``, ``send_raw``, ``raw_message``: the ``hexa_ipc`` bus) is read
and written through it, with no ``can.Message`` per frame (``on_frame`` still gets messages,
built only then), a cycle's frames at once where it has ``send_raw_many``; any other python-can
bus goes through ``recv``/``send``. Without ``on_frame``, a read decodes its frames under one
take of the lock and hands the complete sets to ``on_state`` after it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import can

from hexa_runtime.deadline import run_at_rate
from hexa_runtime.realtime import check_priority, make_current_thread_realtime

from .bridge_core import BridgeCore, DriveState

#: frames decoded per :meth:`BridgeRunner.read`: four cycles of a full feedback set (6 feedback
#: frames, plus status and effort); more waiting means the host fell behind
READ_MAX_FRAMES = 32
#: frames taken off the bus per read at most (the rest wait for the next cycle)
READ_MAX_BACKLOG = 256

StateCallback = Callable[[DriveState, float], None]  # (state, CAN receive timestamp)
FrameCallback = Callable[[can.Message, bool], None]  # (frame, is_rx)


def has_raw_api(bus: object) -> bool:
    """Whether ``bus`` has the raw frame API of :class:`~hexa_hil_bridge.ipc_bus.IpcBus`
    (looked up on the class, so a mock's invented attributes do not count)."""
    cls = type(bus)
    return all(callable(getattr(cls, n, None)) for n in ("recv_raw", "send_raw", "raw_message"))


class BridgeRunner:
    """Runs a :class:`BridgeCore` on ``bus`` in real time (see the module docstring)."""

    def __init__(
        self,
        bus: can.BusABC,
        core: BridgeCore,
        on_state: StateCallback | None = None,
        on_frame: FrameCallback | None = None,
        send_timeout: float = 0.002,
        lock: threading.Lock | None = None,
        late_state_cycles: float = 5.0,
        priority: int = 0,
    ) -> None:
        #: SCHED_FIFO priority the cycle thread asks for (0: none)
        self.priority = check_priority(priority)
        #: how the cycle thread is scheduled: "not started", "outside cycle", or the note of
        #: make_current_thread_realtime ("SCHED_FIFO 50", "normal scheduling: ...")
        self.scheduling = "not started"
        self.bus = bus
        self.raw_io = has_raw_api(bus)  #: read and write through the bus's raw API
        #: the bus's ``send_raw_many`` (a cycle's frames at once), if it has one and raw_io
        self._send_many: Callable[[list[tuple[int, bytes]]], list[int]] | None = (
            getattr(bus, "send_raw_many", None)
            if self.raw_io and callable(getattr(type(bus), "send_raw_many", None))
            else None
        )
        self.core = core
        self.on_state = on_state
        self.on_frame = on_frame
        self.send_timeout = send_timeout
        self.lock = lock if lock is not None else threading.Lock()  #: guards every core call
        self.loop_overruns = 0
        self.tx_errors = 0
        self.handler_errors = 0
        #: complete feedback sets not handed to ``on_state`` because their frame was already more
        #: than ``late_state_cycles`` cycles old when its turn came (newer ones are queued behind).
        #: 5 cycles: a set this old is of no use to a 500 Hz loop any more.
        #: (2 cycles, tried first, dropped 15 % of the sets in a loaded demo and so made the
        #: controller's feedback stale by itself.)
        self.late_states_skipped = 0
        #: frames read but not decoded because a backlog had built up (read() keeps the newest)
        self.rx_backlog_dropped = 0
        self.rx_before_start = 0  #: frames found waiting at the first read (outside cycle)
        self._fresh = False
        self.rx_backlog_events = 0  #: reads that dropped a backlog
        self.rx_backlog_max = 0  #: the largest number of frames one read found waiting
        self.late_state_age = late_state_cycles / core.config.cycle_hz if late_state_cycles else 0.0
        self.last_handler_error: BaseException | None = None
        self.periods: list[float] = []  #: measured cycle periods (s), bounded
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._notifier: can.Notifier | None = None
        self._last_cycle: float | None = None

    def start(self, threads: bool = True) -> None:
        """Activate the core; with ``threads``, start receiving and cycling on threads of its own
        (else the caller calls :meth:`read` and :meth:`write` every cycle)."""
        with self.lock:
            self.core.activate()
        self._stop.clear()
        self._last_cycle = None
        self.scheduling = "not started"  # until the new thread says
        if not threads:
            self.scheduling = "outside cycle"
            self._fresh = True  # the first read() discards what queued up before it
            return
        self._notifier = can.Notifier(self.bus, [self._on_message], timeout=0.05)
        self._thread = threading.Thread(target=self._loop, name="hil_bridge_cycle", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the cycle, send the core's last frames (DISABLE), stop receiving."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        with self.lock:
            frames = self.core.deactivate()
        self._send(frames)
        if self._notifier is not None:
            self._notifier.stop(timeout=1.0)
            self._notifier = None

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def _loop(self) -> None:
        self.scheduling = make_current_thread_realtime(self.priority)
        run_at_rate(self.core.config.cycle_hz, self._stop, self._cycle, self._count_overrun)

    def _count_overrun(self, missed: int) -> None:
        self.loop_overruns += 1  # too late: skipped ahead rather than burst

    def _cycle(self, now: float) -> None:
        last = self._last_cycle
        if last is not None and len(self.periods) < 200_000:
            self.periods.append(now - last)
        self._last_cycle = now
        self.write(now)

    def _discard_waiting(self, limit: int = 100_000) -> None:
        """Frames that queued up before the outside cycle's first read (from before activation,
        and while the rest of the process started) are stale: passed to ``on_frame`` (a
        recording stays whole) and counted in :attr:`rx_before_start`, not decoded."""
        recv, on_frame = self.bus.recv, self.on_frame
        for _ in range(limit):
            msg = recv(0.0)
            if msg is None:
                break
            self.rx_before_start += 1
            if on_frame is not None:
                on_frame(msg, True)

    def read(self, max_frames: int = READ_MAX_FRAMES, max_backlog: int = READ_MAX_BACKLOG) -> int:
        """Take the frames already waiting on the bus (no wait); returns how many were handled.

        Bounded, so that an overload shows as counted drops and never as a stalled cycle: at
        most ``max_backlog`` frames are taken off the bus per call, and of those only the newest
        ``max_frames`` are decoded; the older ones are dropped and counted in
        :attr:`rx_backlog_dropped` (still passed to ``on_frame``, so a recording stays whole).
        A backlog larger than ``max_backlog`` shrinks by that much every cycle.
        """
        if self._fresh:
            self._fresh = False
            self._discard_waiting()
        if self.raw_io:
            return self._read_raw(max_frames, max_backlog)
        recv = self.bus.recv
        frames: list[can.Message] = []
        while len(frames) < max_backlog:
            msg = recv(0.0)
            if msg is None:
                break
            frames.append(msg)
        frames = self._newest(frames, max_frames, lambda m: m)
        for msg in frames:
            self._on_message(msg)
        return len(frames)

    def _newest(
        self, frames: list[Any], max_frames: int, message: Callable[[Any], Any]
    ) -> list[Any]:
        """The newest ``max_frames`` of a read; the older ones are counted as a dropped backlog
        and passed to ``on_frame`` (as ``message(frame)``), so a recording stays whole."""
        if len(frames) > self.rx_backlog_max:
            self.rx_backlog_max = len(frames)
        excess = len(frames) - max_frames
        if excess <= 0:
            return frames
        self.rx_backlog_dropped += excess
        self.rx_backlog_events += 1
        with self.lock:
            self.core.frames_dropped()
        on_frame = self.on_frame
        if on_frame is not None:
            for frame in frames[:excess]:
                on_frame(message(frame), True)
        return frames[excess:]

    def _read_raw(self, max_frames: int, max_backlog: int) -> int:
        """:meth:`read` through the bus's raw API: the same bounds, counters and callbacks."""
        bus = self.bus
        frames = bus.recv_raw(max_backlog)  # type: ignore[attr-defined]
        frames = self._newest(frames, max_frames, bus.raw_message)  # type: ignore[attr-defined]
        if self.on_frame is not None:  # frame by frame, the callback first (a recording)
            raw_message = bus.raw_message  # type: ignore[attr-defined]
            for raw in frames:
                self._on_message(raw_message(raw))
            return len(frames)
        # No frame callback: the frames are decoded under one take of the lock, and the complete
        # feedback sets are handed on after it (on_state publishes: not under the core's lock).
        core, on_state = self.core, self.on_state
        on_core_frame = core.on_frame
        monotonic = time.monotonic
        states: list[tuple[DriveState, float]] = []
        with self.lock:
            for raw in frames:
                try:
                    state = on_core_frame(raw[1], raw[2], monotonic(), is_error=raw[3])
                except Exception as exc:  # noqa: BLE001 - a bad frame must never kill the cycle
                    self.handler_errors += 1
                    self.last_handler_error = exc
                    continue
                if state is not None:
                    states.append((state, raw[0]))
        if states and on_state is not None:
            late = self.late_state_age
            for state, stamp in states:
                if late and time.time() - stamp > late:
                    self.late_states_skipped += 1
                    continue
                try:
                    on_state(state, stamp)
                except Exception as exc:  # noqa: BLE001
                    self.handler_errors += 1
                    self.last_handler_error = exc
        return len(frames)

    def write(self, now: float) -> None:
        """One cycle of the core at ``now``: send its frames, pass on the bus state."""
        with self.lock:
            frames = self.core.cycle(now)
        self._send(frames)
        state = getattr(self.bus, "state", None)
        name = getattr(state, "name", "ACTIVE")
        if name != "ACTIVE":
            with self.lock:
                self.core.on_bus_state(name)

    def _send(self, frames: list[tuple[int, bytes]]) -> None:
        if self.raw_io:
            if self._send_many is not None:
                failed = set(self._send_many(frames))
                self.tx_errors += len(failed)
                if self.on_frame is not None:
                    for i, (arb, data) in enumerate(frames):
                        if i not in failed:
                            self._tx_frame(can.Message(arbitration_id=arb, data=data,
                                                       is_extended_id=False))  # fmt: skip
                return
            send_raw = self.bus.send_raw  # type: ignore[attr-defined]
            for arb, data in frames:
                try:
                    send_raw(arb, data)
                except can.CanError:
                    self.tx_errors += 1
                    continue
                if self.on_frame is not None:
                    self._tx_frame(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
            return
        for arb, data in frames:
            msg = can.Message(arbitration_id=arb, data=data, is_extended_id=False)
            try:
                self.bus.send(msg, timeout=self.send_timeout)
            except can.CanError:
                self.tx_errors += 1
                continue
            if self.on_frame is not None:
                self._tx_frame(msg)

    def _tx_frame(self, msg: can.Message) -> None:
        """A frame just sent, to ``on_frame`` (stamped now)."""
        msg.timestamp = time.time()
        self.on_frame(msg, False)  # type: ignore[misc]

    def _on_message(self, msg: can.Message) -> None:
        try:
            if self.on_frame is not None:
                self.on_frame(msg, True)
            with self.lock:
                state = self.core.on_frame(
                    msg.arbitration_id, msg.data, time.monotonic(), is_error=msg.is_error_frame
                )
            if state is not None and self.on_state is not None:
                # Behind (the receive thread did not get the GIL or the CPU for a while): the
                # frames queued behind this one carry newer sets, so publishing this stale one
                # only adds work and delay. Decoded it is (the core's state stays exact).
                late = self.late_state_age
                if late and time.time() - msg.timestamp > late:
                    self.late_states_skipped += 1
                    return
                self.on_state(state, msg.timestamp)
        except Exception as exc:  # noqa: BLE001 - a bad frame must never kill the receive thread
            self.handler_errors += 1
            self.last_handler_error = exc
