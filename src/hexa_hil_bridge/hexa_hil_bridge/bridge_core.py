"""Host side of the hexa CAN protocol, without ROS: the functional core of ``hil_bridge``.

:class:`BridgeCore` turns drive effort commands into the cyclic host frames (heartbeat, HOST_CMD_A
and HOST_CMD_B) and received target frames into drive states (continuous multi-turn positions in
rad, velocities in rad/s, applied efforts in N·m), and watches the link: target silent, CAN error
frames (bus-off, error passive), bursts of malformed frames, the target's own state and faults.

It never sleeps and never reads a clock: every call takes the time (seconds, any monotonic
origin), so the same code runs in real time (the node's cycle thread) and in lockstep (tests,
bag regression). It is not thread-safe; the node serialises calls with one lock.

Safety rules (what "ends commanding" means): while the bridge has a fault, or its effort command
is older than ``command_timeout``, or the bridge is not active, it sends no HOST_CMD frames and
asks the target for DISABLE in its heartbeat; the target's own watchdog then brakes. A bridge
fault stays until :meth:`BridgeCore.reset` (an explicit reset), which also sends FAULT_RESET.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

from hexa_runtime.joints import JOINT_NAMES  # the one list of drive names of the suite

from . import feedback as _feedback
from . import protocol as p
from .compiled import compiled
from .errors import HilBridgeError
from .feedback import make_feedback_axes
from .protocol import codec as _codec

__all__ = ["JOINT_NAMES", "BridgeConfig", "BridgeCore", "BridgeError", "BridgeFault", "DriveState"]

# Linux CAN error frame classes (linux/can/error.h), as python-can reports them in the id.
CAN_ERR_CRTL = 0x00000004
CAN_ERR_BUSOFF = 0x00000040
CAN_ERR_CRTL_RX_PASSIVE = 0x10
CAN_ERR_CRTL_TX_PASSIVE = 0x20


def frame_bits(dlc: int) -> int:
    """Worst-case length on the wire (bits, with bit stuffing and the 3-bit interframe space) of a
    classic CAN frame with an 11-bit id and ``dlc`` data bytes (see docs/protocol.md)."""
    return 8 * dlc + 47 + (34 + 8 * dlc - 1) // 4


_FRAME_BITS = tuple(frame_bits(n) for n in range(9))  # per data length 0..8 (on_frame)
_FB_BASE = p.ID_FEEDBACK[0]  # feedback ids are _FB_BASE + axis, axis 0..5
#: a status or effort frame's counter must be 1.._MAX_GAP ahead of the last on its id (up to two
#: frames lost); after _RESYNC misses in a row on an id (a longer outage) it is a new start
_MAX_GAP, _RESYNC = 3, 3
_AXIS_FLAGS = _codec._AXIS_FLAGS
_COMPLETE, _CRC, _COUNTER, _IMPLAUSIBLE = (
    _feedback.COMPLETE,
    _feedback.CRC,
    _feedback.COUNTER,
    _feedback.IMPLAUSIBLE,
)


class BridgeError(HilBridgeError, ValueError):
    """A command or parameter given to the bridge is malformed; the message says what is allowed."""


class BridgeFault(enum.IntFlag):
    """Faults the host side detects (latched until :meth:`BridgeCore.reset`)."""

    NONE = 0
    TARGET_SILENT = 1 << 0  #: no feedback for ``silent_cycles`` cycles
    BUS_OFF = 1 << 1  #: a CAN bus-off error frame (or bus state) was seen
    ERROR_PASSIVE = 1 << 2  #: the controller went error passive
    MALFORMED_BURST = 1 << 3  #: more than ``malformed_limit`` bad frames within a second
    TARGET_REBOOTED = 1 << 4  #: the target's boot count changed while active


@dataclass(frozen=True)
class BridgeConfig:
    """Parameters of the host side (SI units)."""

    cycle_hz: float = float(p.CYCLE_HZ)
    heartbeat_period: float = 0.020  #: s, as in the DBC (also sent at once on a mode change)
    command_timeout: float = 0.050  #: s; an older effort command is not sent
    silent_cycles: int = 5  #: cycles without any feedback frame -> TARGET_SILENT
    malformed_limit: int = 20  #: malformed frames within one second -> MALFORMED_BURST
    max_effort: float = 30.0  #: N·m; a larger commanded effort is rejected (not clamped)
    #: rad/s; a position step between two feedback frames faster than this is implausible (a
    #: corrupted or forged frame whose CRC passed): dropped, and counted as malformed
    max_drive_speed: float = 50.0
    #: rad/s²; with it a feedback frame must also be consistent with the last one on its axis:
    #: velocity changed by at most this times the time between them, position moved by what the
    #: two velocities say (docs/protocol.md, "Plausibility"); 0 turns the check off (a board
    #: whose velocity filter lags the position by more than 1.5 cycles needs a larger value)
    max_drive_acceleration: float = 1000.0

    def __post_init__(self) -> None:
        rules = (
            ("cycle_hz", 1.0 <= self.cycle_hz <= 2000.0, "in [1, 2000] Hz"),
            ("heartbeat_period", 0.0 < self.heartbeat_period <= 0.1, "in (0, 0.1] s"),
            ("command_timeout", 0.0 < self.command_timeout <= 1.0, "in (0, 1] s"),
            ("silent_cycles", 1 <= self.silent_cycles <= 1000, "an integer in [1, 1000]"),
            ("malformed_limit", 1 <= self.malformed_limit <= 100000, "an integer in [1, 100000]"),
            ("max_effort", 0.0 < self.max_effort <= 32.767, "in (0, 32.767] N·m (wire range)"),
            ("max_drive_speed", 0.0 < self.max_drive_speed <= 1000.0, "in (0, 1000] rad/s"),
            (
                "max_drive_acceleration",
                0.0 <= self.max_drive_acceleration <= 1.0e6,
                "in [0, 1e6] rad/s² (0: no consistency check)",
            ),
        )
        for name, ok, rule in rules:
            if not ok:
                raise BridgeError(f"parameter {name} = {getattr(self, name)!r} must be {rule}")


@dataclass
class Stats:
    """Counters for diagnostics (monotonic, never reset by a fault reset)."""

    tx_frames: int = 0
    rx_frames: int = 0
    rx_feedback: int = 0
    rx_malformed: int = 0  #: decode failed (unknown id, length, CRC, range)
    rx_host_ids: int = 0  #: frames on host ids seen on the bus (another host? a loop-back?)
    rx_counter_errors: int = 0  #: target frames with a repeated or jumping counter
    #: feedback dropped: its position jumped faster than max_drive_speed, or it disagreed with
    #: the last frame of its axis beyond max_drive_acceleration
    rx_implausible: int = 0
    rx_error_frames: int = 0
    commands_rejected: int = 0  #: malformed effort commands refused by set_command
    cycles: int = 0
    cycles_without_feedback: int = 0
    late_feedback: int = 0  #: cycles where the feedback set was incomplete at the next cycle
    states_published: int = 0
    tx_bits: int = 0  #: worst-case bits on the wire of the frames sent (for the bus load)
    rx_bits: int = 0  #: the same for the frames received


@dataclass(frozen=True)
class DriveState:
    """One complete set of drive feedback (order :data:`JOINT_NAMES`)."""

    stamp: float  #: receive time of the frame that completed the set (s, the caller's clock)
    positions: tuple[float, ...]  #: rad, continuous (unwrapped multi-turn)
    velocities: tuple[float, ...]  #: rad/s
    #: N·m, applied torque as last reported by the target (NaN until the first report)
    efforts: tuple[float, ...]
    flags: tuple[p.AxisFlag, ...]


@dataclass
class _Link:
    last_counter: dict[int, int | None] = field(default_factory=dict)
    counter_misses: dict[int, int] = field(default_factory=dict)  #: id -> misses in a row
    #: status/effort frame per id waiting for the next to continue its counter (_continued)
    pending: dict[int, p.Status | p.Effort] = field(default_factory=dict)
    efforts: tuple[float, ...] = (math.nan,) * 6
    status: p.Status | None = None
    boot_count: int | None = None
    last_rx: float | None = None


class BridgeCore:
    """Host side of the protocol (see the module docstring)."""

    def __init__(self, config: BridgeConfig | None = None) -> None:
        self.config = config or BridgeConfig()
        self.stats = Stats()
        self.faults = BridgeFault.NONE
        self.fault_reasons: list[str] = []
        self.active = False
        self._mode = p.Mode.DISABLE
        self._mode_changed = False
        self._reset_pending = False
        self._hb_counter = 0
        self._cmd_counter = 0
        self._last_hb: float | None = None
        self._efforts: tuple[float, ...] | None = None
        self._efforts_stamp = -math.inf
        self._link = _Link()
        cfg = self.config
        #: the feedback path (C when built): positions, velocities, flags per axis
        self._fb = make_feedback_axes(cfg.cycle_hz, cfg.max_drive_speed, cfg.max_drive_acceleration)
        #: both command frames of a cycle in C (two encode_command calls), or None
        self._encode_commands = compiled("encode_commands")
        self._malformed_times: deque[float] = deque()
        self._silent = 0
        self._last_state: DriveState | None = None

    # ------------------------------------------------------------------ inputs
    def activate(self) -> None:
        """Start cyclic exchange: heartbeats; commands once the mode is ENABLE and efforts fresh."""
        self.active = True

    def deactivate(self) -> list[tuple[int, bytes]]:
        """Stop commanding; returns the last frame to send: a heartbeat asking for DISABLE."""
        was_active = self.active
        self.active = False
        self._efforts = None
        self._set_mode(p.Mode.DISABLE)
        self._mode_changed = False
        if not was_active:
            return []
        frame = p.encode_heartbeat(self._hb_counter, p.Mode.DISABLE)
        self._hb_counter = p.next_counter(self._hb_counter)
        self.stats.tx_frames += 1
        return [frame]

    def request_mode(self, mode: p.Mode) -> None:
        """Ask the target for DISABLE, ENABLE or ESTOP (FAULT_RESET goes through :meth:`reset`)."""
        if mode not in (p.Mode.DISABLE, p.Mode.ENABLE, p.Mode.ESTOP):
            raise BridgeError(f"mode {mode!r}: allowed are DISABLE, ENABLE, ESTOP (reset: reset())")
        if mode == p.Mode.ENABLE and self.faults:
            raise BridgeError(f"cannot enable with bridge faults {self.faults!r}; reset first")
        self._set_mode(mode)

    def resync_positions(self) -> None:
        """Rebuild the multi-turn positions from the next feedback frames' wire values (20-bit
        counts: the angles within the turn, as at start-up; the wire holds no more).
        Puts right a multi-turn count that a corrupted frame moved. Raises BridgeError while
        commanding (the positions would change under the controller)."""
        if self.active and self._mode != p.Mode.DISABLE:
            raise BridgeError("resync the positions only while disabled")
        self._fb.resync()

    def frames_dropped(self) -> None:
        """The caller dropped received frames (a backlog): the feedback counters may have
        wrapped, so each axis starts again with its next two consecutive frames."""
        self._fb.forget_counters()

    def reset(self) -> None:
        """Explicit fault reset: clear the bridge's latched faults and send FAULT_RESET once."""
        self.faults = BridgeFault.NONE
        self.fault_reasons.clear()
        self._silent = 0
        self._malformed_times.clear()
        if self._link.status is not None:
            self._link.boot_count = self._link.status.boot_count
        self._reset_pending = True
        self._mode = p.Mode.DISABLE
        self._mode_changed = True

    def set_command(self, efforts: Sequence[float], stamp: float) -> None:
        """Efforts (N·m, order JOINT_NAMES) to send from now on; raises BridgeError if malformed.

        A malformed command is counted and changes nothing: the previous command ages out after
        ``command_timeout`` and commanding stops.
        """
        try:
            vals = tuple(map(float, efforts))
        except (TypeError, ValueError):
            self.stats.commands_rejected += 1
            raise BridgeError(f"efforts must be 6 numbers (N·m), got {efforts!r}") from None
        if len(vals) != 6:
            self.stats.commands_rejected += 1
            raise BridgeError(f"efforts must have 6 values (drive_a1..drive_b3), got {len(vals)}")
        limit = self.config.max_effort  # finite: NaN and ±inf fail the comparison below
        lo = -limit
        for k, v in enumerate(vals):
            if not lo <= v <= limit:
                self.stats.commands_rejected += 1
                raise BridgeError(
                    f"effort of {JOINT_NAMES[k]} = {v!r} must be finite and within ±{limit} N·m"
                )
        self._efforts = vals
        self._efforts_stamp = stamp

    def on_frame(
        self, arbitration_id: int, data: bytes | bytearray, stamp: float, *, is_error: bool = False
    ) -> DriveState | None:
        """Feed one received frame; returns a new complete :class:`DriveState` when one is ready."""
        st = self.stats
        st.rx_frames += 1
        n = len(data)
        st.rx_bits += _FRAME_BITS[n] if n < 8 else _FRAME_BITS[8]
        if is_error:
            st.rx_error_frames += 1
            self._on_error_frame(arbitration_id, bytes(data))
            return None
        axis = arbitration_id - _FB_BASE
        if 0 <= axis < 6 and n == 6 and type(data) in (bytes, bytearray):
            # Feedback, the 6 frames of every cycle: CRC, decode and checks in one call.
            return self._taken(self._fb.take(axis, data, stamp), stamp)
        if arbitration_id in p.HOST_IDS:
            st.rx_host_ids += 1  # our own frames echoed, or a second host: ignore, count
            return None
        try:
            msg = p.decode(arbitration_id, data)
        except p.ProtocolError:
            self._malformed(stamp, "malformed frame")
            return None
        link = self._link
        if isinstance(msg, p.Feedback):
            code = self._fb.take_fields(
                msg.axis, msg.counter, int(msg.flags), msg.position_counts, msg.velocity, stamp
            )
            return self._taken(code, stamp)
        assert isinstance(msg, (p.Status, p.Effort))  # host ids were filtered out above
        taken = self._continued(arbitration_id, msg, stamp)
        if taken is None:
            return None
        msg = taken
        if isinstance(msg, p.Status):
            link.status = msg
            if link.boot_count is None:
                link.boot_count = msg.boot_count
            elif msg.boot_count != link.boot_count and self.active:
                link.boot_count = msg.boot_count
                self._fault(BridgeFault.TARGET_REBOOTED, "the target rebooted (boot count changed)")
        elif isinstance(msg, p.Effort):
            link.efforts = tuple(msg.efforts)
        return None

    def _taken(self, code: int, stamp: float) -> DriveState | None:
        """Count what the feedback path did with a frame (:mod:`.feedback`); the drive state
        when the set is complete. Dropped frames never reach the multi-turn count, the
        positions or a drive state."""
        if code <= _COMPLETE:
            self.stats.rx_feedback += 1
            self._link.last_rx = stamp
            self._silent = 0
            return self._complete_set(stamp) if code == _COMPLETE else None
        if code == _CRC:
            self._malformed(stamp, "CRC error")
        elif code == _COUNTER:
            self.stats.rx_counter_errors += 1
        elif code == _IMPLAUSIBLE:
            self.stats.rx_implausible += 1
            self._malformed(stamp, "implausible feedback (position or velocity step)")
        return None

    def _continued(
        self, arbitration_id: int, msg: p.Status | p.Effort, stamp: float
    ) -> p.Status | p.Effort | None:
        """Status and effort frames are taken one frame late: a frame counts once the next on
        its id continues its counter (1.._MAX_GAP ahead). Returns the frame so confirmed, if
        any. A forged frame that passed the CRC and the counter clashes with the genuine one
        before or after it: both are dropped (the next genuine frame comes a period later)."""
        link = self._link
        pending = link.pending.pop(arbitration_id, None)
        if pending is not None:
            if 1 <= (msg.counter - pending.counter) & 0xF <= _MAX_GAP:
                link.last_counter[arbitration_id] = pending.counter
                link.counter_misses[arbitration_id] = 0
                link.pending[arbitration_id] = msg
                link.last_rx = stamp
                self._silent = 0
                return pending
        else:
            last = link.last_counter.get(arbitration_id)
            # one more lost than for feedback: the frame before may have been dropped in a clash
            if last is None or 1 <= (msg.counter - last) & 0xF <= _MAX_GAP + 1:
                link.pending[arbitration_id] = msg
                return None
        # A clash, or a counter off the last taken: dropped. After _RESYNC in a row (the
        # target rebooted, or a long outage) the frame is a new start.
        self.stats.rx_counter_errors += 1
        misses = link.counter_misses.get(arbitration_id, 0) + 1
        link.counter_misses[arbitration_id] = misses
        if misses >= _RESYNC:
            link.pending[arbitration_id] = msg
        return None

    def _complete_set(self, stamp: float) -> DriveState:
        """Every axis has reported since the last set: the new :class:`DriveState`."""
        fb = self._fb
        self.stats.states_published += 1
        self._last_state = DriveState(
            stamp,
            tuple(fb.positions),
            tuple(fb.velocities),
            self._link.efforts,
            tuple([_AXIS_FLAGS[b] for b in fb.flag_bits]),
        )
        return self._last_state

    def on_bus_state(self, state: str) -> None:
        """Bus state polled from the interface (python-can BusState name: ACTIVE/PASSIVE/ERROR)."""
        if state == "ERROR":
            self._fault(BridgeFault.BUS_OFF, "CAN controller reports bus-off (BusState.ERROR)")
        elif state == "PASSIVE":
            self._fault(BridgeFault.ERROR_PASSIVE, "CAN controller is error passive")

    # ------------------------------------------------------------------ the cycle
    def cycle(self, now: float) -> list[tuple[int, bytes]]:
        """One control cycle at time ``now``: the frames to send (may be empty)."""
        st = self.stats
        st.cycles += 1
        link = self._link
        if self._fb.fresh:
            st.late_feedback += 1  # a set started but did not complete within a cycle
        if link.last_rx is None or now - link.last_rx > 1.5 / self.config.cycle_hz:
            st.cycles_without_feedback += 1
            self._silent += 1
            if self.active and self._silent >= self.config.silent_cycles:
                self._fault(
                    BridgeFault.TARGET_SILENT,
                    f"no frame from the target for {self._silent} cycles",
                )
        out: list[tuple[int, bytes]] = []
        if not self.active:
            return out
        hb_due = self._last_hb is None or now - self._last_hb >= self.config.heartbeat_period - 1e-9
        if hb_due or self._mode_changed or self._reset_pending:
            mode = p.Mode.FAULT_RESET if self._reset_pending else self._mode
            out.append(p.encode_heartbeat(self._hb_counter, mode))
            self._hb_counter = p.next_counter(self._hb_counter)
            self._last_hb = now
            self._mode_changed = False
            self._reset_pending = False
        if self.commanding(now):
            e = self._efforts
            assert e is not None
            c = self._cmd_counter
            enc = self._encode_commands
            pair = enc(c, e) if enc is not None else None
            if pair is not None:  # the compiled codec (None: not the common case)
                out.extend(pair)
            else:
                out.append(p.encode_command(0, c, e[0:3]))
                out.append(p.encode_command(1, c, e[3:6]))
            self._cmd_counter = p.next_counter(c)
        st.tx_frames += len(out)
        st.tx_bits += sum([_FRAME_BITS[len(d)] for _, d in out])  # classic frames: <= 8
        return out

    def commanding(self, now: float) -> bool:
        """True when this cycle sends effort commands."""
        return (
            self.active
            and not self.faults
            and self._mode == p.Mode.ENABLE
            and self._efforts is not None
            and now - self._efforts_stamp <= self.config.command_timeout
        )

    # ------------------------------------------------------------------ outputs
    @property
    def mode(self) -> p.Mode:
        return self._mode

    @property
    def target_status(self) -> p.Status | None:
        return self._link.status

    @property
    def last_state(self) -> DriveState | None:
        return self._last_state

    def summary(self, now: float) -> dict[str, object]:
        """Key values for /diagnostics."""
        st = self.stats
        status = self._link.status
        return {
            "active": self.active,
            "mode_request": self._mode.name,
            "commanding": self.commanding(now),
            "bridge_faults": self.faults.name if self.faults else "none",
            "fault_reasons": "; ".join(self.fault_reasons) or "none",
            "target_state": status.state.name if status else "unknown",
            "target_faults": (status.faults.name or "none") if status else "unknown",
            "target_rejected_frames": status.rejected if status else -1,
            "target_tec": status.tec if status else -1,
            "target_rec": status.rec if status else -1,
            "target_boot_count": status.boot_count if status else -1,
            **{k: v for k, v in vars(st).items()},
        }

    # ------------------------------------------------------------------ internals
    def _set_mode(self, mode: p.Mode) -> None:
        if mode != self._mode:
            self._mode = mode
            self._mode_changed = True

    def _fault(self, fault: BridgeFault, reason: str) -> None:
        if not fault & self.faults:
            self.faults |= fault
            self.fault_reasons.append(reason)
        self._efforts = None
        if self._mode == p.Mode.ENABLE:
            self._set_mode(p.Mode.DISABLE)

    def _malformed(self, stamp: float, reason: str) -> None:
        self.stats.rx_malformed += 1
        q = self._malformed_times
        q.append(stamp)
        while q and stamp - q[0] > 1.0:
            q.popleft()
        if len(q) > self.config.malformed_limit:
            self._fault(
                BridgeFault.MALFORMED_BURST,
                f"{len(q)} malformed frames within 1 s (limit {self.config.malformed_limit})",
            )

    def _on_error_frame(self, arbitration_id: int, data: bytes) -> None:
        if arbitration_id & CAN_ERR_BUSOFF:
            self._fault(BridgeFault.BUS_OFF, "CAN bus-off (error frame)")
        if arbitration_id & CAN_ERR_CRTL and len(data) > 1:
            if data[1] & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE):
                self._fault(BridgeFault.ERROR_PASSIVE, "CAN controller error passive (error frame)")
