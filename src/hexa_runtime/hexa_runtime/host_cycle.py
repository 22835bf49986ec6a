"""``HostCycle``: one real-time thread for the bridge, the controller and the setpoint stream.

Run on their own (separate processes, or ``all_in_one --separate-loops``), the three nodes each
keep deadline threads of their own: the bridge's CAN receive (python-can Notifier) and cycle
threads, the controller's loop, ik_service's setpoint stream; and the setpoints, drive states and
commands pass between them over DDS, each through an executor callback. In one interpreter that
is about eight wake-ups and GIL hand-overs per 2 ms cycle, and on this project's 2-core machines
the feedback reached the controller tens of ms late (docs/performance.md, "Session 3" and "The
host cycle").

When the bridge and the controller are in one process (ik_service too, or not), the all-in-one
runner drives them from this one thread instead, the way ros2_control's controller manager runs
read → update → write. Every cycle, in this order:

1. **read**: every CAN frame already waiting (:meth:`CycleHardware.cycle_read`). Each complete
   drive state is published on ``/hexa/drive_states`` as before, and handed to the controller
   (:meth:`CycleController.feed_state`) and to the setpoint stream's FK
   (:meth:`CycleSetpoints.feed_drive_states`);
2. **setpoint**: the streaming tick (:meth:`CycleSetpoints.step`), published on
   ``/hexa/drive_setpoints`` and handed to the controller;
3. **update**: the controller's cycle (:meth:`CycleController.step`), published on
   ``/hexa/drive_commands``;
4. **write**: the command and the bridge's cycle (:meth:`CycleHardware.cycle_write`): heartbeat
   and command frames.

The three participants are typed protocols, as ros2_control's hardware and controller
interfaces are: hil_bridge implements :class:`CycleHardware`, the controller
:class:`CycleController`, ik_service :class:`CycleSetpoints`; the cycle touches nothing else of
them.

The topics, services and diagnostics are the same as with separate loops, so recorders and users'
nodes see no difference; what differs is that the three nodes do not subscribe those three
topics from each other (a command published on ``/hexa/drive_commands`` by another node is not
heard by this bridge). Without ik_service in the process the controller still takes its
setpoints from ``/hexa/drive_setpoints``, e.g. from your own IK node. The thread asks for
SCHED_FIFO (:mod:`hexa_runtime.realtime`).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any, Protocol

from .deadline import run_at_rate
from .realtime import make_current_thread_realtime

LOOP_PRIORITY = 50  #: SCHED_FIFO priority of the cycle thread (as the controller's own loop)
STAGES = ("read", "setpoint", "update", "write")  #: the stages of :attr:`HostCycle.profile`
PROFILE_MAX = 500_000  #: cycles a profile keeps at most (about 17 min at 500 Hz)


class HostCycleError(ValueError):
    """The nodes cannot share one cycle (the message says why)."""


class CycleHardware(Protocol):
    """The bridge's side of the cycle (hil_bridge built with ``host_cycle=True``)."""

    #: called by :meth:`cycle_read` with (state, CAN time, its CDR bytes) per complete state
    state_hook: Callable[[Any, float, bytes], None] | None
    #: the cycle's rate: the bridge refuses to be configured to another
    required_cycle_hz: float | None

    @property
    def cycle_hz(self) -> float: ...

    def cycle_read(self) -> int:
        """Take the frames waiting; return how many. Raises on a bus error."""
        ...

    def cycle_write(self, now: float, efforts: list[float] | None, /) -> None:
        """Take the command (None: none this cycle), send the cycle's frames. Raises on a bus
        error."""
        ...

    def count_overrun(self) -> None: ...


class CycleController(Protocol):
    """The controller's side (built with ``host_cycle=True``)."""

    loop_scheduling: str

    @property
    def rate_hz(self) -> float: ...

    def feed_state(self, q: list[float], v: list[float], stamp: float | None, /) -> None: ...

    def feed_setpoint(
        self,
        q: list[float],
        v: list[float] | None,
        stamp: float | None,
        efforts: list[float] | None = None,
        /,
    ) -> None: ...

    def step(self, now: float) -> list[float] | None:
        """One control cycle (never raises); the efforts to send, or None."""
        ...

    def count_overrun(self) -> None: ...

    def log_error(self, text: str) -> None: ...


class CycleSetpoints(Protocol):
    """The setpoint stream's side (ik_service built with ``host_cycle=True``)."""

    rate: float  #: Hz

    def step(self, now: float, wall_ns: int) -> Any:
        """One streaming tick (never raises): a setpoint with ``angles`` and ``velocity``, or
        None."""
        ...

    def feed_drive_states(self, data: bytes) -> None: ...

    def count_missed(self, missed: int) -> None: ...


class HostCycle:
    """Drives ``bridge``, ``controller`` and ``ik`` (the three protocols above); ``ik`` may be
    None (the controller then subscribes its setpoints: ``cycle_setpoints=False``).

    Each stage is isolated: a bus error in read or write is counted (:attr:`read_errors`,
    :attr:`write_errors`) and logged, and the rest of the cycle still runs, so the controller
    goes on supervising (it faults on the stale feedback). The bridge's stages run under its
    lock (inside ``cycle_read``/``cycle_write``), which its lifecycle transitions take too: no
    frame goes out after its deactivation, and no read touches a bus being closed."""

    def __init__(
        self, bridge: CycleHardware, controller: CycleController, ik: CycleSetpoints | None = None
    ) -> None:
        rates = {"hil_bridge cycle_rate": bridge.cycle_hz}
        rates["controller rate_hz"] = controller.rate_hz
        if ik is not None:
            rates["ik_service control_rate"] = ik.rate
        if len({float(r) for r in rates.values()}) != 1:
            listed = ", ".join(f"{k} = {v:g} Hz" for k, v in rates.items())
            raise HostCycleError(
                f"one host cycle needs equal rates, got {listed}; set them equal or run the "
                "nodes' own loops (all_in_one --separate-loops)"
            )
        self.rate_hz = float(controller.rate_hz)
        self.bridge, self.controller, self.ik = bridge, controller, ik
        self.scheduling = "not started"  #: how the thread is scheduled (realtime.py's note)
        #: None, or a list that gets each cycle's thread CPU time per stage (ns; STAGES order):
        #: set it to [] to measure (bench/host_cycle.py does)
        self.profile: list[tuple[int, int, int, int]] | None = None
        self.cycles = 0  #: cycles run
        self.overruns = 0  #: times the cycle fell more than one period behind and skipped ahead
        self.frames_read = 0
        self.read_errors = 0
        self.write_errors = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        bridge.state_hook = self._on_state
        bridge.required_cycle_hz = self.rate_hz  # a reconfigure to another rate is refused

    def start(self) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, name="host_cycle", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self.bridge.state_hook = None

    def _on_state(self, state: Any, can_time: float, data: bytes) -> None:
        """A complete drive state, just published by the bridge (inside :meth:`step`'s read)."""
        self.controller.feed_state(list(state.positions), list(state.velocities), can_time)
        if self.ik is not None:
            self.ik.feed_drive_states(data)

    def step(self, now: float, wall_ns: int) -> None:
        """One cycle at ``now`` (monotonic s; ``wall_ns`` the system time of the same instant)."""
        prof = self.profile
        clock = time.thread_time_ns
        t0 = clock() if prof is not None else 0
        try:
            self.frames_read += self.bridge.cycle_read()
        except Exception as exc:  # noqa: BLE001 - e.g. the bus went down
            self.read_errors += 1
            self._log(f"CAN read failed: {exc!r}")
        t1 = clock() if prof is not None else 0
        if self.ik is not None:
            sp = self.ik.step(now, wall_ns)  # never raises
            if sp is not None:
                effort = getattr(sp, "effort", ())  # the torque feedforward, if it has one
                self.controller.feed_setpoint(
                    list(sp.angles), list(sp.velocity), wall_ns * 1e-9,
                    list(effort) if effort else None,
                )  # fmt: skip
        t2 = clock() if prof is not None else 0
        efforts = self.controller.step(now)  # never raises
        t3 = clock() if prof is not None else 0
        try:
            self.bridge.cycle_write(now, efforts)
        except Exception as exc:  # noqa: BLE001
            self.write_errors += 1
            self._log(f"CAN write failed: {exc!r}")
        if prof is not None and len(prof) < PROFILE_MAX:
            prof.append((t1 - t0, t2 - t1, t3 - t2, clock() - t3))

    def _log(self, text: str) -> None:
        self.controller.log_error(f"host cycle: {text}")

    def _loop(self) -> None:
        self.scheduling = make_current_thread_realtime(LOOP_PRIORITY)
        self.controller.loop_scheduling = self.scheduling
        run_at_rate(self.rate_hz, self._stop, self._cycle, self._count_late)

    def _count_late(self, missed: int) -> None:
        """Skipped ahead ``missed`` periods: counted as each node counts its own."""
        self.overruns += 1
        self.controller.count_overrun()
        self.bridge.count_overrun()
        if self.ik is not None:
            self.ik.count_missed(missed)

    def _cycle(self, now: float) -> None:
        self.cycles += 1
        try:
            self.step(now, time.time_ns())
        except Exception as exc:  # noqa: BLE001 - the cycle must never die
            self._log(f"cycle failed: {exc!r}")
