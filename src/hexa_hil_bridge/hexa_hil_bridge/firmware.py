"""Firmware of the simulated C2000 target: what the DSP does each control cycle (ROS-free).

One :meth:`Firmware.step` is one control-interrupt period ``dt`` (2 ms at 500 Hz). Host frames
handed to :meth:`Firmware.receive` between two steps are the frames the CAN controller received
in that period. Each step, in the order a C2000 ISR does it:

1. sample the encoders (+ injected noise), update the velocity estimate, check plausibility;
2. apply the heartbeat mode requests received since the last step, in order;
3. evaluate the fault causes (timeouts, error bursts, sensor faults, stall), latch them, and go
   to FAULT on a new one;
4. output: in ENABLED the last accepted commanded torques, otherwise zero torque and the brake;
   the plant advances by ``dt`` with that output;
5. build this cycle's frames (TARGET_FB_0..5 every cycle; TARGET_STATUS and TARGET_EFFORT every
   40 ms, read from the DBC's GenMsgCycleTime; EFFORT half a period after STATUS to spread the
   bus load), each id with its own rolling counter, and pass them through the fault injection.

State machine (protocol.State):

* BOOT → IDLE after ``boot_time``. Frames received during BOOT are ignored (the CAN controller
  is not up yet; counted in ``ignored_in_boot``, not as rejections). REBOOTED is set at boot.
* IDLE → ENABLED on a heartbeat ENABLE, only if no fault bit is set (REBOOTED included: the host
  acknowledges a reboot with FAULT_RESET first). The heartbeat is fresh by construction. The
  command buffer is zeroed on enabling: only commands received after it are applied (a command
  that arrived in the same period as the ENABLE heartbeat is discarded: one cycle of 0 N·m).
* ENABLED → IDLE on DISABLE. IDLE or ENABLED → FAULT when any fault bit other than REBOOTED
  becomes set.
* FAULT → IDLE on FAULT_RESET when every cause is gone (bits whose cause is gone are cleared;
  bits whose cause persists stay, and so does the state). ENABLE in FAULT/ESTOP is ignored.
* any state but BOOT → ESTOP on a heartbeat ESTOP; ESTOP latches (Fault.ESTOP) until a
  FAULT_RESET, which goes to IDLE (or to FAULT if another cause persists). An ESTOP request with
  a valid CRC is honoured even when its counter check fails (fail-safe; the frame is still
  counted as a counter rejection).

Fault causes and when a cause is "gone" (for FAULT_RESET):

* COMMAND_TIMEOUT: while ENABLED, HOST_CMD_A or HOST_CMD_B not accepted for more than
  ``command_timeout`` (measured from enabling at the latest). An event: gone at once.
* HEARTBEAT_TIMEOUT: no heartbeat accepted for more than ``heartbeat_timeout`` (the timer starts
  at the first heartbeat after boot), unless the last one requested DISABLE and the target is not
  ENABLED: a host that disabled the drives may stop (an orderly stop leaves the target IDLE
  without a fault). Gone when a heartbeat arrives.
* CRC_ERRORS / COUNTER_ERRORS / RANGE_ERRORS: more than ``*_error_limit`` rejections of that kind
  within ``error_window``. Gone when the count in the window is back at or below the limit.
* VERSION_MISMATCH: the last heartbeat carried protocol_version != 2 (its mode is ignored, the
  frame counts as rejected, reason "version"; it still proves the host is alive).
* AXIS_STUCK: an axis commanded with ``|torque| >= stall_torque`` moved slower than
  ``stall_velocity`` for ``stall_time``. ENCODER_FAULT: an encoder step between two samples
  implies more than ``encoder_max_speed``; held for ``error_window`` after the last jump.
* BUS_ERROR: the bus layer reports error passive (TEC or REC >= 128) or bus-off.
* REBOOTED: an event (set at boot). ESTOP: gone once the last heartbeat no longer requests ESTOP.

Rejections (counted per reason in :attr:`Firmware.rejections`, and in ``rejected``, the status
byte, mod 256): "unknown_id" (not a host id, extended or remote frame), "length", "crc",
"counter" (repeated or stale/jumping counter, :func:`protocol.counter_ok`), "range" (mode 4..15,
reserved bits set, ``|effort| > torque_limit``), "version". A rejected frame changes nothing
but the counters. The last accepted counter of an id is forgotten when that id was silent for
longer than its timeout (heartbeat: ``heartbeat_timeout``, commands: ``command_timeout``), so a
restarted host's first frame is accepted whatever its counter, as after boot.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import fields
from typing import Any

from . import protocol as p
from .firmware_config import (  # this module's API too
    FaultInjection,
    FirmwareConfig,
    FirmwareConfigError,
    _dbc_period,
)

__all__ = [
    "REJECT_REASONS", "FaultInjection", "Firmware", "FirmwareConfig", "FirmwareConfigError",
]  # fmt: skip
from .plant import NUM_AXES, Plant, VelocityEstimator

REJECT_REASONS = ("unknown_id", "length", "crc", "counter", "range", "version")

_NON_LATCHING_FOR_STATE = p.Fault.REBOOTED  # set at boot; blocks ENABLE but is not a FAULT
_ERROR_FAULTS = {
    "crc": p.Fault.CRC_ERRORS,
    "counter": p.Fault.COUNTER_ERRORS,
    "range": p.Fault.RANGE_ERRORS,
}


def _threshold(p: float) -> int:
    """A probability as the C firmware's 32-bit threshold (hexa_rng_threshold): a draw of
    ``getrandbits(32) <= threshold`` has probability p; integers only in the cycle."""
    x = math.ceil(p * 4294967296.0) - 1.0
    return 0 if x <= 0.0 else (4294967295 if x >= 4294967295.0 else int(x))


class Firmware:
    """The target's firmware around a :class:`~hexa_hil_bridge.plant.Plant`.

    ``receive(id, data)`` hands it one received frame; ``step()`` runs one control cycle and
    returns the frames to send as ``(arbitration_id, data)``. ``time`` is the firmware time
    (cycles · dt); everything is deterministic for a given seed.
    """

    def __init__(
        self,
        plant: Plant,
        config: FirmwareConfig | None = None,
        faults: FaultInjection | None = None,
    ) -> None:
        self.plant = plant
        self.config = config if config is not None else FirmwareConfig()
        self.faults = faults if faults is not None else FaultInjection()
        self.dt = plant.dt
        c = self.config
        cyc = self._cycles
        self._boot_cycles = cyc(c.boot_time)
        self._hb_timeout = cyc(c.heartbeat_timeout)
        self._cmd_timeout = cyc(c.command_timeout)
        self._window = max(1, cyc(c.error_window))
        self._stall_cycles = max(1, cyc(c.stall_time))
        status_period = c.status_period or _dbc_period(p.ID_STATUS, 0.040)
        effort_period = c.effort_period or _dbc_period(p.ID_EFFORT, 0.040)
        self._status_every = max(1, cyc(status_period))
        self._effort_every = max(1, cyc(effort_period))
        self._jump_limit = (
            c.encoder_max_speed * self.dt * plant.params.counts_per_rev / (2.0 * math.pi)
        )
        self._rng = random.Random(self.faults.seed)
        self.cycle = 0  # cycles since the simulation started (not reset by a reboot)
        self.boot_count = 0
        self.tec = 0
        self.rec = 0
        self._bus_error = False
        # Totals over the whole run (a reboot does not reset these; ``rejected`` is per boot).
        self.frames_received = 0
        self.frames_sent = 0
        self.rx_dropped = 0
        self.tx_dropped = 0
        self.ignored_in_boot = 0
        self.accepted: dict[int, int] = {i: 0 for i in sorted(p.HOST_IDS)}
        self._boot()

    # ---------------------------------------------------------------- helpers and boot

    def _cycles(self, seconds: float) -> int:
        return int(math.ceil(seconds / self.dt - 1e-9))

    @property
    def time(self) -> float:
        """Firmware time [s] since the simulation started."""
        return self.cycle * self.dt

    def _boot(self) -> None:
        """Power-on / reset: RAM state cleared, BOOT, REBOOTED, boot_count + 1."""
        self.boot_count = (self.boot_count + 1) & 0xFF
        self.state = p.State.BOOT
        self.faults_word = p.Fault.REBOOTED
        self._boot_end = self.cycle + self._boot_cycles
        self.rejected = 0  # the status byte's count (mod 256 on the wire)
        self.rejections: dict[str, int] = dict.fromkeys(REJECT_REASONS, 0)
        self._reject_times: dict[str, deque[int]] = {k: deque() for k in _ERROR_FAULTS}
        self._last_counter: dict[int, int | None] = dict.fromkeys(p.HOST_IDS, None)
        self._last_accept: dict[int, int | None] = dict.fromkeys(p.HOST_IDS, None)
        self._last_command_counter = 0
        self._command = [0.0] * NUM_AXES
        self._mode_events: list[p.Mode] = []
        self._hb_last: int | None = None
        self._hb_mode: p.Mode | None = None
        self._version_ok = True
        self._enabled_at = 0
        self._stall = [0] * NUM_AXES
        self._axis_fault = [False] * NUM_AXES
        self._encoder_jump_at: int | None = None
        self._last_counts: list[int] | None = None
        self._tx_counter: dict[int, int] = dict.fromkeys(p.TARGET_IDS, 0)
        self._tx_queue: deque[list[tuple[int, bytes]]] = deque()
        self._velocity = VelocityEstimator(
            self.dt, self.plant.params.velocity_filter_tau, self.plant.params.counts_per_rev
        )
        self.output = [0.0] * NUM_AXES  # torque requested of the plant this cycle [N·m]
        self.applied = [0.0] * NUM_AXES  # motor torque after the current loop [N·m]
        self.brake = True
        self.counts: list[int] = self.plant.encoder_counts()
        self.velocity = [0.0] * NUM_AXES

    def reboot(self) -> None:
        """Restart the firmware now (fault injection): BOOT, boot_count + 1, REBOOTED."""
        self._boot()

    def set_bus_state(self, tec: int, rec: int, bus_off: bool = False) -> None:
        """CAN error counters from the bus layer (0/0 on virtual buses)."""
        self.tec = max(0, min(255, int(tec)))
        self.rec = max(0, min(255, int(rec)))
        self._bus_error = bool(bus_off) or tec >= 128 or rec >= 128

    # ---------------------------------------------------------------- receive

    def _reject(self, reason: str) -> str:
        self.rejected += 1
        self.rejections[reason] += 1
        times = self._reject_times.get(reason)
        if times is not None:
            times.append(self.cycle)
        return reason

    def receive(
        self,
        arbitration_id: int,
        data: bytes | bytearray,
        *,
        is_extended_id: bool = False,
        is_remote_frame: bool = False,
    ) -> str | None:
        """Handle one received frame; returns None if accepted, else the rejection reason.

        Frames lost to ``rx_drop`` return "dropped", frames during BOOT "boot" (neither counts
        as a rejection).
        """
        self.frames_received += 1
        f = self.faults
        if f.rx_drop > 0.0 and self._rng.getrandbits(32) <= _threshold(f.rx_drop):
            self.rx_dropped += 1
            return "dropped"
        if self.state == p.State.BOOT:
            self.ignored_in_boot += 1
            return "boot"
        if is_extended_id or is_remote_frame or arbitration_id not in p.HOST_IDS:
            return self._reject("unknown_id")
        try:
            msg = p.decode(arbitration_id, data)
        except p.LengthError:
            return self._reject("length")
        except p.CrcError:
            return self._reject("crc")
        except p.UnknownIdError:  # pragma: no cover - filtered above
            return self._reject("unknown_id")
        except p.ProtocolError:  # RangeError: mode 4..15, reserved bits
            return self._reject("range")
        now = self.cycle
        last_accept = self._last_accept[arbitration_id]
        timeout = self._hb_timeout if arbitration_id == p.ID_HEARTBEAT else self._cmd_timeout
        if last_accept is not None and now - last_accept > timeout:
            self._last_counter[arbitration_id] = None  # the stream restarted: like after boot
        if not p.counter_ok(
            self._last_counter[arbitration_id], msg.counter, self.config.counter_max_gap
        ):
            if isinstance(msg, p.Heartbeat) and msg.mode == p.Mode.ESTOP:
                self._mode_events.append(p.Mode.ESTOP)  # fail-safe: never ignore an e-stop
            return self._reject("counter")
        if isinstance(msg, p.Command):
            limit = self.config.torque_limit
            if any(not abs(e) <= limit for e in msg.efforts):
                return self._reject("range")
        elif isinstance(msg, p.Heartbeat) and msg.version != p.PROTOCOL_VERSION:
            self._accept(arbitration_id, msg.counter)
            self._hb_last = now
            self._version_ok = False
            if msg.mode == p.Mode.ESTOP:
                self._mode_events.append(p.Mode.ESTOP)
            return self._reject("version")
        self._accept(arbitration_id, msg.counter)
        if isinstance(msg, p.Command):
            base = 3 * msg.group
            self._command[base : base + 3] = msg.efforts
            self._last_command_counter = msg.counter
        else:
            assert isinstance(msg, p.Heartbeat)
            self._hb_last = now
            self._hb_mode = msg.mode
            self._version_ok = True
            self._mode_events.append(msg.mode)
        return None

    def _accept(self, arbitration_id: int, counter: int) -> None:
        self._last_counter[arbitration_id] = counter
        self._last_accept[arbitration_id] = self.cycle
        self.accepted[arbitration_id] += 1

    # ---------------------------------------------------------------- faults

    def _causes(self) -> p.Fault:
        """The fault causes present now (not the latched word)."""
        now = self.cycle
        causes = p.Fault(0)
        if (
            self._hb_last is not None
            and now - self._hb_last > self._hb_timeout
            and not (self._hb_mode == p.Mode.DISABLE and self.state != p.State.ENABLED)
        ):  # a host that disabled the drives may go away without a fault
            causes |= p.Fault.HEARTBEAT_TIMEOUT
        for reason, bit in _ERROR_FAULTS.items():
            times = self._reject_times[reason]
            while times and now - times[0] >= self._window:
                times.popleft()
            limit = getattr(self.config, f"{reason}_error_limit")
            if len(times) > limit:
                causes |= bit
        if not self._version_ok:
            causes |= p.Fault.VERSION_MISMATCH
        if any(s >= self._stall_cycles for s in self._stall):
            causes |= p.Fault.AXIS_STUCK
        if self._encoder_jump_at is not None and now - self._encoder_jump_at < self._window:
            causes |= p.Fault.ENCODER_FAULT
        if self._bus_error:
            causes |= p.Fault.BUS_ERROR
        if self._hb_mode == p.Mode.ESTOP:
            causes |= p.Fault.ESTOP
        return causes

    def _command_timed_out(self) -> bool:
        now, limit = self.cycle, self._cmd_timeout
        for i in p.ID_COMMAND:
            last = self._last_accept[i]
            since = self._enabled_at if last is None else max(last, self._enabled_at)
            if now - since > limit:
                return True
        return False

    def _apply_mode(self, mode: p.Mode) -> None:
        S = p.State
        if mode == p.Mode.ESTOP:
            self.state = S.ESTOP
            self.faults_word |= p.Fault.ESTOP
        elif mode == p.Mode.ENABLE:
            if self.state == S.IDLE and not self.faults_word:
                self.state = S.ENABLED
                self._enabled_at = self.cycle
                self._stall = [0] * NUM_AXES
                # Commands received before enabling are never applied: start from zero torque.
                self._command = [0.0] * NUM_AXES
        elif mode == p.Mode.DISABLE:
            if self.state == S.ENABLED:
                self.state = S.IDLE
        elif mode == p.Mode.FAULT_RESET and self.state != S.ENABLED:
            self.faults_word &= self._causes()
            if not self.faults_word & (p.Fault.AXIS_STUCK | p.Fault.ENCODER_FAULT):
                self._axis_fault = [False] * NUM_AXES
            if self.state in (S.FAULT, S.ESTOP):
                self.state = S.IDLE if not self.faults_word else S.FAULT

    # ---------------------------------------------------------------- the cycle

    def _sense(self) -> None:
        counts = self.plant.encoder_counts()
        f = self.faults
        if f.encoder_noise_axis is not None and f.encoder_noise_counts > 0:
            n = f.encoder_noise_counts
            counts[f.encoder_noise_axis] += self._rng.randint(-n, n)
        last = self._last_counts
        if last is not None:
            for k in range(NUM_AXES):
                if abs(counts[k] - last[k]) > self._jump_limit:
                    self._encoder_jump_at = self.cycle
                    self._axis_fault[k] = True
        self._last_counts = counts
        self.counts = counts
        self.velocity = self._velocity.update(counts)

    def step(self) -> list[tuple[int, bytes]]:
        """Run one control cycle; returns the frames to send this cycle."""
        f = self.faults
        if f.reboot_at is not None and self.time >= f.reboot_at:
            f.reboot_at = None
            self._boot()
        S = p.State
        if self.state == S.BOOT and self.cycle >= self._boot_end:
            self.state = S.IDLE
        self._sense()
        events, self._mode_events = self._mode_events, []
        for mode in events:
            self._apply_mode(mode)
        if self.state != S.BOOT:
            causes = self._causes()
            if self.state == S.ENABLED and self._command_timed_out():
                causes |= p.Fault.COMMAND_TIMEOUT
            new = causes & ~self.faults_word
            self.faults_word |= causes
            if new & ~_NON_LATCHING_FOR_STATE and self.state in (S.IDLE, S.ENABLED):
                self.state = S.FAULT
        enabled = self.state == S.ENABLED
        # Output, held over the period.
        stuck = f.stuck_axis
        self.plant.stuck = [k == stuck for k in range(NUM_AXES)]
        torque = list(self._command) if enabled else [0.0] * NUM_AXES
        self.output = torque
        torque = [0.0 if k == f.dead_axis else x for k, x in enumerate(torque)]  # a lost drive
        self.brake = not enabled
        self.plant.step(torque, self.brake)
        self.applied = self.plant.torque
        # Stall detection (evaluated into the causes next cycle).
        for k in range(NUM_AXES):
            if (
                enabled
                and abs(torque[k]) >= self.config.stall_torque
                and abs(self.velocity[k]) < self.config.stall_velocity
            ):
                self._stall[k] += 1
                if self._stall[k] >= self._stall_cycles:
                    self._axis_fault[k] = True
            else:
                self._stall[k] = 0
        frames = self._frames(enabled)
        self.cycle += 1
        return self._inject_tx(frames)

    def _next(self, arbitration_id: int) -> int:
        c = self._tx_counter[arbitration_id]
        self._tx_counter[arbitration_id] = p.next_counter(c)
        return c

    def _frames(self, enabled: bool) -> list[tuple[int, bytes]]:
        S, A = p.State, p.AxisFlag
        base = A.ENABLED if enabled else A(0)
        if self.brake:
            base |= A.BRAKE
        in_fault = self.state in (S.FAULT, S.ESTOP)
        out: list[tuple[int, bytes]] = []
        for k in range(NUM_AXES):
            flags = base
            if in_fault or self._axis_fault[k]:
                flags |= A.FAULT
            if self.plant.saturated[k]:
                flags |= A.SATURATED
            vel = max(-16.0, min(15.9921875, self.velocity[k]))
            out.append(
                p.encode_feedback(
                    k,
                    self._next(p.ID_FEEDBACK[k]),
                    int(flags),
                    p.wrap_position(self.counts[k]),
                    vel,
                )  # fmt: skip
            )
        since_boot = self.cycle - (self._boot_end - self._boot_cycles)
        if since_boot % self._status_every == 0:
            out.append(
                p.encode(
                    p.Status(
                        self._next(p.ID_STATUS),
                        self.state,
                        self.faults_word,
                        self.rejected & 0xFF,
                        self.tec,
                        self.rec,
                        self.boot_count,
                    )
                )
            )
        if (since_boot - self._effort_every // 2) % self._effort_every == 0:
            eff = tuple(max(-12.8, min(12.7, x)) for x in self.applied)
            out.append(p.encode(p.Effort(self._next(p.ID_EFFORT), eff)))
        return out

    def _inject_tx(self, frames: list[tuple[int, bytes]]) -> list[tuple[int, bytes]]:
        f, rng = self.faults, self._rng
        if f.tx_drop > 0.0:
            drop = _threshold(f.tx_drop)
            kept = [fr for fr in frames if not rng.getrandbits(32) <= drop]
            self.tx_dropped += len(frames) - len(kept)
            frames = kept
        if f.tx_bit_flip > 0.0:
            flipped = []
            for arbitration_id, data in frames:
                if data and rng.getrandbits(32) <= _threshold(f.tx_bit_flip):
                    b = bytearray(data)
                    bit = rng.randrange(8 * len(b))
                    b[bit >> 3] ^= 1 << (bit & 7)
                    data = bytes(b)
                flipped.append((arbitration_id, data))
            frames = flipped
        self._tx_queue.append(frames)
        out: list[tuple[int, bytes]] = []
        while len(self._tx_queue) > f.tx_delay_cycles:
            out.extend(self._tx_queue.popleft())
        if f.silent:
            self.tx_dropped += len(out)
            return []
        self.frames_sent += len(out)
        return out

    # ---------------------------------------------------------------- introspection

    def status(self) -> p.Status:
        """The status this cycle would report (counter not advanced)."""
        return p.Status(
            self._tx_counter[p.ID_STATUS],
            self.state,
            self.faults_word,
            self.rejected & 0xFF,
            self.tec,
            self.rec,
            self.boot_count,
        )


def as_mapping(obj: Any) -> dict[str, Any]:
    """The YAML form of a config dataclass."""
    return {f.name: getattr(obj, f.name) for f in fields(obj)}
