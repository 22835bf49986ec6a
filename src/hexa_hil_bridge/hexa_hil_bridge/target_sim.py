"""Simulated C2000 target on a python-can bus: firmware + plant, lockstep or real time (ROS-free).

:class:`TargetSim` wraps any ``can.BusABC`` (SocketCAN ``vcan0``, python-can ``virtual``, ...):

* lockstep: :meth:`TargetSim.step` drains every frame already received (non-blocking), runs
  one firmware cycle (which advances the plant by ``dt``) and sends that cycle's frames. Tests and
  replays call it directly: deterministic for a given configuration and seed.
* real time: :meth:`TargetSim.start` / :meth:`TargetSim.stop` run the same step on a thread of
  its own, from absolute deadlines ``t0 + k/rate`` (``time.monotonic()``, sleep to the deadline;
  no rclpy here, docs/architecture.md §3). Each cycle k has its time on the wall clock, and it
  stands in for a DSP that keeps its cycle: it takes only the host frames stamped at or before
  that time (later ones wait for their cycle), and it sends its frames stamped with that time
  (on a bus that keeps the sender's stamps, e.g. python-can virtual with
  ``preserve_timestamps=True``, as the all-in-one runner opens it). When the thread wakes late
  (this interpreter's GIL, the machine), it catches up: the missed cycles run back to back, so
  simulated time stays locked to wall time and the plant moves on with the commands it had,
  as a real board's would. A cycle's time is read from the wall clock at each wake-up (minus
  how late it is), so a step of the system clock moves it along with the host's stamps; a host
  frame stamped later than the wall clock now is taken at once (another clock), so nothing
  waits longer than the catching up. Only beyond :attr:`TargetSim.catch_up_limit` cycles does
  it skip the missed deadlines instead (counted in :attr:`PeriodStats.missed`; simulated time
  then lags wall time). That limit is ``catch_up_cycles`` (default 25 = 50 ms), and never more
  than half the firmware's command or heartbeat timeout: when the whole machine stalls (the
  host too: a VM pause, User-Mode Linux), there are no host frames to catch up with, and
  catching up further would turn the stall into a watchdog fault the board would not see.

Console script ``target_sim`` (``ros2 run hexa_hil_bridge target_sim``): see :func:`main`. On
SocketCAN and ``hexa_ipc`` it runs the C firmware's executable (``firmware_c/``,
:mod:`hexa_hil_bridge.c_target`), as a real board runs its own C; on another python-can
interface this module's loop with the C firmware through ctypes; ``--impl python`` this loop on
the Python firmware, the C one's test oracle.
Configuration: ``config/target_sim.yaml`` (plain YAML, not ROS parameters; this is not a node).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

import can

from hexa_runtime.realtime import check_priority, make_current_thread_realtime

from .firmware import REJECT_REASONS, Firmware
from .ipc_bus import INTERFACE as IPC_INTERFACE
from .ipc_bus import register as register_ipc
from .plant import Plant
from .target_config import TargetConfig, TargetConfigError, default_config_path

# Linux <linux/can/error.h>: error-class bits in the id of an error frame, data[1] and counters.
_CAN_ERR_CRTL = 0x004
_CAN_ERR_BUSOFF = 0x040
_CAN_ERR_CNT = 0x200
_CAN_ERR_CRTL_PASSIVE = 0x10 | 0x20  # RX_PASSIVE | TX_PASSIVE


#: cycles the real-time loop runs back to back after waking late (50 ms at 500 Hz); beyond: skip
CATCH_UP_CYCLES = 25

#: SCHED_FIFO priority of the real-time thread in the all-in-one runner: above the host's
#: deadline threads (50), as the simulated DSP should keep its cycle better than the host. The
#: target_sim program asks for it only with --realtime-priority (in User-Mode Linux, one CPU, a
#: FIFO target starved the bridge process until the target's command watchdog fired)
REALTIME_PRIORITY = 60


@dataclass
class PeriodStats:
    """Real-time loop statistics: lateness of each step's start behind its deadline [s]."""

    cycles: int = 0
    missed: int = 0  # deadlines skipped: a step started more than catch_up_cycles periods late
    caught_up: int = 0  # cycles run more than one period late, back to back (catching up)
    max_step_time: float = 0.0  # longest step() [s]
    lateness: deque[float] = field(default_factory=lambda: deque(maxlen=100_000))

    def percentile(self, q: float) -> float:
        if not self.lateness:
            return 0.0
        data = sorted(self.lateness)
        return data[min(len(data) - 1, int(q / 100.0 * len(data)))]

    def summary(self) -> str:
        if not self.cycles:
            return "no real-time cycles"
        worst = max(self.lateness) if self.lateness else 0.0
        return (
            f"lateness p50 {self.percentile(50) * 1e3:.3f} ms, p99 {self.percentile(99) * 1e3:.3f}"
            f" ms, max {worst * 1e3:.3f} ms, caught up {self.caught_up}, missed {self.missed}, "
            f"longest step {self.max_step_time * 1e6:.0f} us"
        )


#: the firmware implementations: the C firmware (ctypes) or the Python one (the test oracle)
IMPLS = ("c", "python")


class TargetSim:
    """Firmware + plant on a python-can bus. The bus stays owned by the caller (not closed).

    ``impl``: ``"c"``, the C firmware and plant through ctypes
    (:class:`~hexa_hil_bridge.c_target.CFirmware`, which releases the GIL while it steps), or
    ``"python"`` (:class:`~hexa_hil_bridge.firmware.Firmware`, its test oracle; the default of
    this class, whose tests pin the Python behaviour)."""

    def __init__(
        self,
        bus: can.BusABC,
        config: TargetConfig | None = None,
        *,
        send_timeout: float = 0.0005,
        catch_up_cycles: int = CATCH_UP_CYCLES,
        impl: str = "python",
    ) -> None:
        if impl not in IMPLS:
            raise TargetConfigError(f"impl must be one of {IMPLS}, got {impl!r}")
        self.impl = impl
        self.catch_up_cycles = self.check_catch_up_cycles(catch_up_cycles)
        self.bus = bus
        self.config = config if config is not None else TargetConfig()
        c = self.config
        self.period = 1.0 / c.rate_hz
        watchdog = min(c.firmware.command_timeout, c.firmware.heartbeat_timeout)
        #: cycles the loop catches up at most: catch_up_cycles, and half the shorter watchdog
        self.catch_up_limit = min(catch_up_cycles, int(0.5 * watchdog / self.period))
        self.firmware: Any
        if impl == "c":
            from .c_target import CFirmware  # (ctypes and the build only when asked for)

            self.firmware = CFirmware(c)  # initial positions: the config's, else home
            self.plant: Any = self.firmware.plant
        else:
            if c.mechanism.enabled:
                raise TargetConfigError("mechanism.enabled: the Python plant (impl='python', "
                                        "the oracle) has no mechanism; use impl='c'")
            q0 = None
            if c.initial_positions_deg is not None:
                q0 = [math.radians(x) for x in c.initial_positions_deg]
            self.plant = Plant(c.plant, self.period, q0)
            self.firmware = Firmware(self.plant, c.firmware, dataclasses.replace(c.faults))
        self.send_timeout = send_timeout
        self.frames_received = 0
        self.frames_sent = 0
        self.send_errors = 0
        self.receive_errors = 0
        self.error_frames = 0
        self.error: BaseException | None = None  # what ended the real-time thread, if anything
        self.stats = PeriodStats()
        self._cycles = 0  #: steps run (fw.cycle is a ctypes call with the C firmware)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.scheduling = "not started"  #: how the real-time thread is scheduled (start())
        self._tec = self._rec = 0
        self._bus_off = False
        self._pending: deque[can.Message] = deque()  #: received, stamped after this cycle
        self._t0 = 0.0  #: monotonic start of the real-time loop (cycle 0)
        #: host frames stamped later than the wall clock when taken (a clock other than ours)
        self.future_stamped = 0

    @property
    def held_frames(self) -> int:
        """Host frames received but held for a later cycle (stamped after the current one)."""
        return len(self._pending)

    @staticmethod
    def check_catch_up_cycles(value: object) -> int:
        """``value`` if it is a valid ``catch_up_cycles``; raises TargetConfigError otherwise."""
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 10_000:
            raise TargetConfigError(
                f"catch_up_cycles must be an integer in 0..10000, got {value!r}"
            )
        return value

    # ---------------------------------------------------------------- lockstep

    def step(self, cycle_time: float | None = None) -> None:
        """Drain received frames (non-blocking), run one cycle, send the cycle's frames.

        ``cycle_time`` (s since the epoch; the real-time loop gives each cycle's): only frames
        stamped at or before it are taken now; later ones wait for their cycle, unless stamped
        later than the wall clock now (another clock: taken at once, counted in
        :attr:`future_stamped`). The cycle's frames go out stamped with it. None (lockstep):
        every frame received so far is taken, and the frames go out stamped now."""
        with self._lock:
            fw, bus, pending = self.firmware, self.bus, self._pending
            wall = time.time()
            while True:
                try:
                    msg = bus.recv(timeout=0.0)
                except can.CanError:
                    self.receive_errors += 1
                    break
                if msg is None:
                    break
                pending.append(msg)
            while pending:
                if cycle_time is not None and pending[0].timestamp > cycle_time:
                    if pending[0].timestamp <= wall + self.period:
                        break  # sent after this cycle's time: its own cycle takes it
                    self.future_stamped += 1  # not this clock: never held back
                msg = pending.popleft()
                if msg.is_error_frame:
                    self._error_frame(msg)
                    continue
                self.frames_received += 1
                fw.receive(
                    msg.arbitration_id,
                    bytes(msg.data),
                    is_extended_id=msg.is_extended_id,
                    is_remote_frame=msg.is_remote_frame,
                )
            self._cycles += 1
            if self._cycles % 20 == 1:  # the bus state every 20 cycles (as from cycle 0)
                self._poll_bus_state()
            for arbitration_id, data in fw.step():
                out = can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)
                out.timestamp = cycle_time if cycle_time is not None else wall
                try:
                    bus.send(out, timeout=self.send_timeout)
                    self.frames_sent += 1
                except can.CanError:
                    self.send_errors += 1

    def _error_frame(self, msg: can.Message) -> None:
        self.error_frames += 1
        cls, data = msg.arbitration_id, msg.data
        if cls & _CAN_ERR_CNT and len(data) >= 8:
            self._tec, self._rec = data[6], data[7]
        passive = bool(cls & _CAN_ERR_CRTL and len(data) >= 2 and data[1] & _CAN_ERR_CRTL_PASSIVE)
        self._bus_off = bool(cls & _CAN_ERR_BUSOFF) or passive
        self.firmware.set_bus_state(self._tec, self._rec, self._bus_off)

    def _poll_bus_state(self) -> None:
        try:
            state = self.bus.state
        except (NotImplementedError, can.CanError, AttributeError):
            return
        bad = state in (can.BusState.PASSIVE, can.BusState.ERROR) or self._bus_off
        self.firmware.set_bus_state(self._tec, self._rec, bad)

    def run_steps(self, n: int) -> None:
        for _ in range(n):
            self.step()

    # ---------------------------------------------------------------- run-time control

    def set_faults(self, **changes: Any) -> None:
        """Change fault-injection knobs at run time (validated; thread-safe)."""
        with self._lock:
            if self.impl == "c":
                self.firmware.set_faults(**changes)
            else:
                self.firmware.faults = dataclasses.replace(self.firmware.faults, **changes)

    def reboot(self) -> None:
        """Restart the target's firmware now (thread-safe)."""
        with self._lock:
            self.firmware.reboot()

    # ---------------------------------------------------------------- real time

    def start(self, priority: int = 0) -> None:
        """Run :meth:`step` at ``rate_hz`` on a thread of its own, from absolute deadlines.

        ``priority`` (0..99, else ValueError) > 0: the thread asks for SCHED_FIFO at that priority
        (:func:`hexa_runtime.realtime.make_current_thread_realtime`; refused: normal
        scheduling). A real DSP keeps its cycle to the microsecond; a simulated one that wakes
        late reports the plant's state late, which the host sees as tracking error that is not
        the controller's. How it came out: :attr:`scheduling`."""
        check_priority(priority)
        if self._thread is not None and self._thread.is_alive():
            raise RuntimeError("TargetSim is already running")
        self._stop.clear()
        self._thread = threading.Thread(
            target=self._run, args=(priority,), name="target_sim", daemon=True
        )
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the real-time thread (the bus stays open)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def _run(self, priority: int = 0) -> None:
        self.scheduling = make_current_thread_realtime(priority) if priority > 0 else "normal"
        try:
            self._loop()
        except Exception as exc:  # noqa: BLE001 - reported by main() and .error
            self.error = exc
            print(f"target_sim: real-time loop stopped: {exc!r}", file=sys.stderr)

    def _loop(self) -> None:
        period, stats, stop = self.period, self.stats, self._stop
        t0 = self._t0 = time.monotonic()
        k = 0
        while not stop.is_set():
            deadline = t0 + k * period
            now = time.monotonic()
            if deadline > now:
                if stop.wait(deadline - now):
                    break
                now = time.monotonic()
            late = now - deadline
            behind = int(late / period)
            if behind > self.catch_up_limit:  # too far behind: skip, simulated time lags
                stats.missed += behind
                k += behind
                deadline += behind * period
                late -= behind * period
            elif behind:
                stats.caught_up += 1  # run now; the next deadline is past too: back to back
            stats.lateness.append(late)
            # this cycle's time on the wall clock, read now (a clock step moves it too)
            self.step(time.time() - (time.monotonic() - deadline))
            stats.max_step_time = max(stats.max_step_time, time.monotonic() - now)
            stats.cycles += 1
            k += 1

    # ---------------------------------------------------------------- reporting

    def stats_dict(self) -> dict[str, Any]:
        """How the real-time loop kept its cycle, and the frame counts (JSON-ready)."""
        st = self.stats
        return {
            "scheduling": self.scheduling,
            "cycles": st.cycles,
            "lateness_p50_ms": round(st.percentile(50) * 1e3, 3),
            "lateness_p99_ms": round(st.percentile(99) * 1e3, 3),
            "lateness_max_ms": round(max(st.lateness, default=0.0) * 1e3, 3),
            "caught_up": st.caught_up,
            "missed": st.missed,
            "longest_step_ms": round(st.max_step_time * 1e3, 3),
            "frames_sent": self.frames_sent,
            "frames_received": self.frames_received,
            "send_errors": self.send_errors,
            #: frames a peer of a hexa_ipc bus (the host, the tap) had no room for (None on
            #: other buses)
            "bus_dropped": getattr(self.bus, "dropped", None),
            "state": self.firmware.state.name,
            "faults": int(self.firmware.faults_word),  #: latched fault bits (st_faults)
        }

    def summary(self) -> str:
        fw = self.firmware
        reasons = ", ".join(f"{r} {fw.rejections[r]}" for r in REJECT_REASONS)
        total_rejected = sum(fw.rejections.values())
        return (
            f"target_sim: {fw.cycle} cycles ({fw.time:.2f} s simulated at {self.config.rate_hz:g}"
            f" Hz), frames sent {self.frames_sent}, received {self.frames_received}, rejected "
            f"{total_rejected} ({reasons}), send errors {self.send_errors}, state "
            f"{fw.state.name}, faults 0x{int(fw.faults_word):04X}, boot_count {fw.boot_count}"
        )


# -------------------------------------------------------------------- console script


def _encoder_noise(text: str) -> tuple[int, int]:
    try:
        axis, counts = (int(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected AXIS:COUNTS, got {text!r}") from None
    return axis, counts


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="target_sim",
        description="Simulated hexa C2000 target (firmware + six drives) on a CAN bus.",
    )
    ap.add_argument("--interface", default="socketcan", help="python-can interface (socketcan)")
    ap.add_argument(
        "--impl", choices=IMPLS, default="c",
        help="c (default): the C firmware (its executable on socketcan and hexa_ipc, through "
        "ctypes on other interfaces); python: the Python firmware (the test oracle)",
    )  # fmt: skip
    ap.add_argument("--channel", default="vcan0", help="CAN channel (vcan0)")
    ap.add_argument("--bitrate", type=int, default=None, help="bitrate, if the interface sets it")
    ap.add_argument("--rate", type=float, default=None, help="cycle rate in Hz (config: 500)")
    ap.add_argument("--config", type=Path, default=None,
                    help="target_sim YAML (default: the package's config/target_sim.yaml)")
    mech = ap.add_argument_group("mechanism (override the config's mechanism: section)")
    mech.add_argument(
        "--mechanism", choices=("on", "off"), default=None,
        help="on: the drives move the closed chain (the YAML's default); off: six independent "
        "drives (what --impl python always runs)",
    )  # fmt: skip
    mech.add_argument("--payload-kg", type=float, default=None,
                      help="payload on the simulated platform [kg] (a point mass)")
    mech.add_argument("--payload-com", type=float, nargs=3, default=None, metavar="M",
                      help="its centre of mass in hexa_platform [m] (default 0 0 0)")
    ap.add_argument("--duration", type=float, default=0.0, help="seconds; 0 = until SIGINT/TERM")
    ap.add_argument(
        "--stats-file", type=Path, default=None,
        help="at the end, write how the loop kept its cycle (lateness, missed, frames) as JSON",
    )  # fmt: skip
    ap.add_argument(
        "--exit-with-parent", action="store_true",
        help="stop (as on SIGTERM) once the process that started this one is gone",
    )  # fmt: skip
    ap.add_argument(
        "--catch-up-cycles",
        type=int,
        default=CATCH_UP_CYCLES,
        help="cycles the real-time loop runs back to back to catch up after waking late; "
        "further behind it skips them (default 25 = 50 ms at 500 Hz)",
    )
    ap.add_argument(
        "--realtime-priority",
        type=int,
        default=0,
        help=f"SCHED_FIFO priority of the cycle thread where permitted (e.g. {REALTIME_PRIORITY}, "
        "above the host's loops); default 0 = normal scheduling: on a one-CPU machine a FIFO "
        "target starves the host's processes",
    )
    fi = ap.add_argument_group("fault injection (override the config's faults: section)")
    fi.add_argument("--rx-drop", type=float, help="fraction of received frames dropped")
    fi.add_argument("--tx-drop", type=float, help="fraction of sent frames dropped")
    fi.add_argument(
        "--tx-delay", type=int, dest="tx_delay_cycles", help="delay sent frames (cycles)"
    )
    fi.add_argument("--tx-bit-flip", type=float, help="fraction of sent frames with a flipped bit")
    fi.add_argument("--silent", action="store_true", default=None, help="send nothing")
    fi.add_argument("--stuck-axis", type=int, help="this axis ignores torque")
    fi.add_argument("--dead-axis", type=int, help="this axis's motor gives no torque")
    fi.add_argument("--encoder-noise", type=_encoder_noise, metavar="AXIS:COUNTS")
    fi.add_argument("--reboot-at", type=float, help="reboot the firmware at this time (s)")
    fi.add_argument("--seed", type=int, help="seed of the fault injection")
    return ap


def _config_from_args(args: argparse.Namespace) -> TargetConfig:
    config = TargetConfig.from_yaml(args.config or default_config_path())
    mech: dict[str, Any] = {}
    if args.mechanism is not None:
        mech["enabled"] = args.mechanism == "on"
    elif getattr(args, "impl", "c") == "python":
        mech["enabled"] = False  # the Python plant (the oracle) has no mechanism
    if args.payload_kg is not None:
        mech["payload_mass"] = args.payload_kg
        mech["payload_inertia"] = (0.0,) * 6
    if args.payload_com is not None:
        mech["payload_com"] = tuple(args.payload_com)
    faults: dict[str, Any] = {}
    for name in ("rx_drop", "tx_drop", "tx_delay_cycles", "tx_bit_flip", "silent"):
        if getattr(args, name) is not None:
            faults[name] = getattr(args, name)
    for name in ("stuck_axis", "dead_axis", "reboot_at", "seed"):
        if getattr(args, name) is not None:
            faults[name] = getattr(args, name)
    if args.encoder_noise is not None:
        faults["encoder_noise_axis"], faults["encoder_noise_counts"] = args.encoder_noise
    try:
        changes: dict[str, Any] = {
            "faults": dataclasses.replace(config.faults, **faults),
            "mechanism": dataclasses.replace(config.mechanism, **mech),
        }
        if args.rate is not None:
            changes["rate_hz"] = args.rate
        return dataclasses.replace(config, **changes)
    except ValueError as exc:
        raise TargetConfigError(str(exc)) from None


C_INTERFACES = ("socketcan", IPC_INTERFACE)  #: what the C executable's HAL speaks


def c_command(args: argparse.Namespace, config: TargetConfig) -> list[str]:
    """The C executable's command line for these options (the config as ``--set`` pairs)."""
    from .c_target import config_items, executable_path

    cmd = [str(executable_path()), "--interface", args.interface, "--channel", args.channel]
    for key, value in config_items(config):
        cmd += ["--set", f"{key}={value}"]
    cmd += ["--duration", repr(args.duration), "--catch-up-cycles", str(args.catch_up_cycles)]
    cmd += ["--realtime-priority", str(args.realtime_priority)]
    if args.stats_file is not None:
        cmd += ["--stats-file", str(args.stats_file)]
    if args.exit_with_parent:
        cmd.append("--exit-with-parent")
    return cmd


def _run_c(cmd: list[str], replace_process: bool) -> int:
    """Run the C target: in place of this process (the console script), or as a child whose
    exit status is returned, with SIGINT/SIGTERM passed on (a caller's own process)."""
    sys.stdout.flush()
    if replace_process:
        os.execv(cmd[0], cmd)
    import subprocess

    child = subprocess.Popen(cmd)
    previous = {
        s: signal.signal(s, lambda signum, _f: child.send_signal(signum))
        for s in (signal.SIGINT, signal.SIGTERM)
    }
    try:
        return child.wait()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def main(argv: Sequence[str] | None = None) -> int:
    """``target_sim [--interface I] [--channel C] [--rate HZ] [--config YAML] [--duration S] ...``

    Runs the simulated target in real time until ``--duration`` elapsed or SIGINT/SIGTERM, then
    closes the bus and prints a one-line summary. Exit status 0; 2 on a configuration or bus-open
    error; 1 if the real-time loop stopped on an error.
    """
    args = _parser().parse_args(argv)
    try:
        config = _config_from_args(args)
        TargetSim.check_catch_up_cycles(args.catch_up_cycles)
        check_priority(args.realtime_priority, "--realtime-priority")
    except ValueError as exc:  # TargetConfigError is one
        print(f"target_sim: configuration error: {exc}", file=sys.stderr)
        return 2
    if args.impl == "c" and args.interface in C_INTERFACES:
        from .c_target import BuildError

        if args.bitrate is not None:
            print("target_sim: --bitrate is ignored by the C target (set it with ip link)",
                  file=sys.stderr)  # fmt: skip
        try:
            cmd = c_command(args, config)
        except (BuildError, ValueError) as exc:
            print(f"target_sim: the C target: {exc}", file=sys.stderr)
            return 2
        return _run_c(cmd, replace_process=argv is None)
    kwargs: dict[str, Any] = {"interface": args.interface, "channel": args.channel}
    if args.bitrate is not None:
        kwargs["bitrate"] = args.bitrate
    if args.interface == IPC_INTERFACE:
        register_ipc()
    try:
        bus = can.Bus(**kwargs)
    except (can.CanError, OSError, ValueError, ImportError) as exc:
        print(f"target_sim: cannot open {args.interface} {args.channel}: {exc}", file=sys.stderr)
        return 2
    done = threading.Event()

    def _on_signal(signum: int, frame: FrameType | None) -> None:
        done.set()

    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    # Other interfaces: this loop, with the C firmware through ctypes (or the Python one).
    try:
        sim = TargetSim(bus, config, catch_up_cycles=args.catch_up_cycles, impl=args.impl)
    except ValueError as exc:  # e.g. a config beyond the C firmware's fixed capacities
        bus.shutdown()
        print(f"target_sim: configuration error: {exc}", file=sys.stderr)
        return 2
    try:
        sim.start(priority=args.realtime_priority)
        end = time.monotonic() + args.duration if args.duration > 0 else math.inf
        parent = os.getppid() if args.exit_with_parent else None
        while sim.running and not done.is_set():
            remaining = end - time.monotonic()
            if remaining <= 0.0 or (parent is not None and os.getppid() != parent):
                break
            done.wait(min(0.2, remaining))
    finally:
        sim.stop()
        bus.shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    print(f"{sim.summary()}; {sim.stats.summary()}; {sim.scheduling}", flush=True)
    if args.stats_file is not None:
        try:
            args.stats_file.write_text(json.dumps(sim.stats_dict(), indent=2))
        except OSError as exc:
            print(f"target_sim: cannot write {args.stats_file}: {exc}", file=sys.stderr)
            return 1
    return 0 if sim.error is None else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
