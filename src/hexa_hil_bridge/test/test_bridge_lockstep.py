"""Bridge (BridgeCore) and target_sim in lockstep on a simulated clock: the protocol's outcomes.

The host side and the simulated target talk on a python-can ``virtual`` bus; the test steps
both at 500 Hz with no wall clock (deterministic: the same on a loaded machine as on an idle one),
with a PD "controller" fed by the bridge's drive states in between. One cycle at time ``t``: the
target runs its cycle (takes the commands it received, advances the plant, sends its frames),
the host decodes them (a complete set is a drive state, and the PD's effort command for it), the
host sends its cycle's frames. So every time below is simulated time, exact to the cycle:
enable and hold, no frame lost, the bus load, each fault detected within its number of cycles
and ending in a safe state. The live tests (test_bridge_with_target.py, real threads; and
test/test_hil_bridge_dds.py, DDS) show the wiring, not these outcomes.
"""

from __future__ import annotations

import itertools
import math
import os
import random
from collections.abc import Callable, Iterator

import can
import pytest

from hexa_hil_bridge import protocol as p
from hexa_hil_bridge.bridge_core import (
    BridgeConfig,
    BridgeCore,
    BridgeError,
    BridgeFault,
    DriveState,
    frame_bits,
)
from hexa_hil_bridge.fast_virtual import FastVirtualBus
from hexa_hil_bridge.firmware import FirmwareConfig
from hexa_hil_bridge.target_sim import TargetConfig, TargetSim

_channels = itertools.count()
# PD for the default simulated drive (J = 0.0448 kg m^2): wn = 60 rad/s, zeta = 0.8.
KP, KD = 160.0, 4.3
LIMIT = 9.0  # N m, inside the drive's 10 N m
BITRATE = 1_000_000  # the bus (docs/protocol.md)


class Rig:
    """BridgeCore and TargetSim stepped together; ``t`` is the simulated time (s). ``impl``:
    the target's firmware, the Python one (the oracle, as test_bridge_with_target.py runs it) or
    the C one (what the demo runs; faster)."""

    def __init__(self, target: TargetConfig | None = None, impl: str = "python") -> None:
        self.channel = ch = f"hexa_bridge_lockstep_{os.getpid()}_{next(_channels)}"
        # (python-can's virtual bus without its deepcopy per frame: the same frames, faster)
        self.bus_host = FastVirtualBus(channel=ch, receive_own_messages=False)
        self.bus_target = FastVirtualBus(channel=ch, receive_own_messages=False)
        self.sim = TargetSim(self.bus_target, target or TargetConfig(), impl=impl)
        self.core = BridgeCore(BridgeConfig())
        self.core.activate()
        self.dt = 1.0 / self.core.config.cycle_hz
        self.t = 0.0
        self.cycles = 0
        self.states: list[DriveState] = []
        #: the PD's targets (None: it commands nothing, as a controller that stopped)
        self.targets: list[float] | None = None
        self.last_command_frame = -math.inf  #: time of the last HOST_CMD frame sent

    def close(self) -> None:
        self.bus_host.shutdown()
        self.bus_target.shutdown()

    def step(self) -> None:
        self.sim.step()
        core = self.core
        while (m := self.bus_host.recv(0.0)) is not None:
            s = core.on_frame(m.arbitration_id, bytes(m.data), self.t, is_error=m.is_error_frame)
            if s is None:
                continue
            self.states.append(s)
            if self.targets is not None:
                core.set_command(
                    [
                        max(-LIMIT, min(LIMIT, KP * (t - q) - KD * v))
                        for t, q, v in zip(self.targets, s.positions, s.velocities, strict=True)
                    ],
                    self.t,
                )
        for arbitration_id, data in core.cycle(self.t):
            if arbitration_id in p.ID_COMMAND:
                self.last_command_frame = self.t
            self.bus_host.send(
                can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)
            )
        self.cycles += 1
        self.t = self.cycles * self.dt

    def run_for(self, seconds: float) -> None:
        for _ in range(int(round(seconds / self.dt))):
            self.step()

    def run_until(self, pred: Callable[[], bool], what: str, seconds: float = 2.0) -> int:
        """Cycles until ``pred`` holds (after the cycle that made it so)."""
        for n in range(1, int(round(seconds / self.dt)) + 1):
            self.step()
            if pred():
                return n
        raise AssertionError(f"lockstep: {what} not within {seconds} s (simulated)")

    @property
    def target_state(self) -> p.State | None:
        s = self.core.target_status
        return None if s is None else s.state

    def enable_and_hold(self, offset_deg: float = 2.0) -> list[float]:
        """Boot, acknowledge REBOOTED, ENABLE, and hold ``offset_deg`` off the start (the sign
        alternating between drives) with the PD."""
        self.run_until(lambda: self.target_state == p.State.IDLE, "target IDLE")
        assert self.core.target_status is not None
        assert self.core.target_status.faults & p.Fault.REBOOTED  # held until the host's reset
        self.core.reset()
        self.run_until(
            lambda: self.core.target_status is not None and not self.core.target_status.faults,
            "REBOOTED acknowledged",
        )
        q0 = self.states[-1].positions
        self.targets = [
            q + math.radians(offset_deg) * (1 if k % 2 else -1) for k, q in enumerate(q0)
        ]
        self.core.request_mode(p.Mode.ENABLE)
        self.run_until(lambda: self.target_state == p.State.ENABLED, "target ENABLED")
        return self.targets

    def braked(self) -> bool:
        return all(self.states[-1].flags[a] & p.AxisFlag.BRAKE for a in range(6))


@pytest.fixture
def rig() -> Iterator[Rig]:
    r = Rig()
    try:
        yield r
    finally:
        r.close()


@pytest.fixture
def c_rig() -> Iterator[Rig]:
    r = Rig(impl="c")
    try:
        yield r
    finally:
        r.close()


def worst_deg(states: list[DriveState], targets: list[float]) -> float:
    return math.degrees(
        max(abs(q - t) for s in states for q, t in zip(s.positions, targets, strict=True))
    )


def test_ten_seconds_lose_no_frame_and_hold_every_axis(rig: Rig) -> None:
    targets = rig.enable_and_hold()
    start = len(rig.states)
    rig.run_for(10.0)
    fw, st = rig.sim.firmware, rig.core.stats
    # every target frame reached the host, every host frame the target (the last cycle's
    # frames are still on the bus for it)
    assert st.rx_frames == rig.sim.frames_sent
    pending = 0
    while rig.sim.bus.recv(0.0) is not None:
        pending += 1
    assert rig.sim.frames_received + rig.sim.held_frames + pending == st.tx_frames
    assert sum(fw.rejections.values()) == 0, fw.rejections
    assert st.rx_malformed == 0 and st.rx_counter_errors == 0 and st.late_feedback == 0
    assert st.rx_feedback == 6 * st.states_published
    boot_cycles = round(fw.config.boot_time * 500) + 1
    assert st.states_published >= fw.cycle - boot_cycles  # a state every cycle once booted
    assert rig.target_state == p.State.ENABLED and not rig.core.faults
    # Held: from 1.5 s on, every axis within 0.05 deg of its target.
    settled = rig.states[start + 750 :]
    assert len(settled) == 10 * 500 - 750
    assert worst_deg(settled, targets) < 0.05, worst_deg(settled, targets)


def test_enable_hold_reject_malformed_then_the_watchdog_brakes() -> None:
    """What test/test_hil_bridge_dds.py once measured live, with the same relaxed watchdog of
    0.1 s the live rig gives the target (bridge_with_sim.py): held 2 s, the diagnostics'
    figures, malformed commands refused, then no command: the bridge stops commanding after its
    command_timeout, the target's watchdog brakes after its own, the drives stand still."""
    rig = Rig(TargetConfig(firmware=FirmwareConfig(command_timeout=0.1)))
    try:
        hold = rig.enable_and_hold(0.0)
        st = rig.core.stats
        bits0, rx0, t0 = st.tx_bits + st.rx_bits, st.rx_frames, rig.t
        rig.run_for(2.0)
        d = rig.core.summary(rig.t)
        assert d["commanding"] is True and d["bridge_faults"] == "none", d
        # the node's figures over these 2 s: 49.1 % worst-case load at 500 Hz (docs/protocol.md)
        load = 100.0 * (st.tx_bits + st.rx_bits - bits0) / (rig.t - t0) / BITRATE
        assert 35.0 < load < 60.0, load
        per_s = (st.rx_frames - rx0) / (rig.t - t0)
        assert 6 * 500 <= per_s < 6 * 500 + 2 * 25 + 1, per_s  # feedback, status, effort
        assert worst_deg(rig.states[-200:], hold) < 0.2
        assert frame_bits(8) == 135  # the worst-case bits the load counts per 8-byte frame
        # Malformed commands are refused, counted, and change nothing.
        rig.targets = None
        before = st.commands_rejected
        for bad in ([1.0], [math.nan] * 6, [100.0] * 6, [0.0] * 7):
            with pytest.raises(BridgeError):
                rig.core.set_command(bad, rig.t)
        assert st.commands_rejected == before + 4
        # No valid command: the last one ages out after command_timeout (50 ms), the target's
        # watchdog (0.1 s) trips at the latest 2 cycles after that, and it brakes.
        last = rig.last_command_frame
        rig.run_until(lambda: not rig.core.commanding(rig.t), "commanding stops", 0.2)
        assert rig.t - last <= rig.core.config.command_timeout + rig.dt + 1e-9
        rig.run_until(lambda: rig.sim.firmware.state == p.State.FAULT, "target FAULT", 0.5)
        assert rig.sim.firmware.faults_word & p.Fault.COMMAND_TIMEOUT
        # (the target hears a frame in its next cycle; the FAULT came in the cycle just run)
        t_fault = rig.t - rig.dt
        assert t_fault - rig.last_command_frame <= 0.1 + 2 * rig.dt + 1e-9, t_fault
        rig.run_until(lambda: rig.target_state == p.State.FAULT, "FAULT reported")
        assert "COMMAND_TIMEOUT" in rig.core.summary(rig.t)["target_faults"]
        rig.run_for(0.05)
        assert rig.braked()
        q1 = rig.states[-1].positions
        rig.run_for(0.3)
        q2 = rig.states[-1].positions
        assert max(abs(a - b) for a, b in zip(q1, q2, strict=True)) < math.radians(0.01)
        assert max(abs(a - b) for a, b in zip(q2, hold, strict=True)) < math.radians(0.5)
    finally:
        rig.close()


def test_target_silent_is_detected_within_three_cycles(rig: Rig) -> None:
    rig.enable_and_hold(0.0)
    rig.run_for(0.2)
    rig.sim.set_faults(silent=True)
    n = rig.run_until(lambda: bool(rig.core.faults & BridgeFault.TARGET_SILENT), "TARGET_SILENT")
    # silent_cycles = 5 cycles without a frame are needed to call it silent; detection itself
    # must come within 3 cycles of that
    assert n <= rig.core.config.silent_cycles + 3, n
    assert not rig.core.commanding(rig.t)
    # The bridge asked for DISABLE and stopped commanding: the target is braked, not enabled.
    rig.run_until(lambda: rig.sim.firmware.state != p.State.ENABLED, "target leaves ENABLED")
    rig.sim.set_faults(silent=False)
    rig.run_until(lambda: bool(rig.states[-1].flags[0] & p.AxisFlag.BRAKE), "brake flag")
    assert rig.braked()
    # The bridge fault stays latched until an explicit reset.
    rig.run_for(0.1)
    assert rig.core.faults & BridgeFault.TARGET_SILENT
    rig.core.reset()
    assert not rig.core.faults


def test_dropped_commands_trip_the_target_watchdog(rig: Rig) -> None:
    rig.enable_and_hold(0.0)
    rig.run_for(0.2)
    rig.sim.set_faults(rx_drop=1.0)  # the target hears nothing any more
    n = rig.run_until(lambda: rig.sim.firmware.state == p.State.FAULT, "target FAULT")
    assert rig.sim.firmware.faults_word & p.Fault.COMMAND_TIMEOUT
    assert n * rig.dt <= rig.sim.firmware.config.command_timeout + 2 * rig.dt + 1e-9, n
    rig.run_until(rig.braked, "brakes in the feedback")


def test_corrupted_target_frames_end_commanding(rig: Rig) -> None:
    rig.enable_and_hold(0.0)
    rig.run_for(0.2)
    # Every frame the target sends gets a flipped bit: each fails its CRC (a single-bit error
    # always does) and counts as malformed; more than malformed_limit in a second is a fault.
    rig.sim.set_faults(tx_bit_flip=1.0)
    n = rig.run_until(lambda: bool(rig.core.faults), "a bridge fault")
    assert rig.core.faults & BridgeFault.MALFORMED_BURST, rig.core.faults
    assert n <= rig.core.config.malformed_limit // 8 + 2, n  # 8 frames a cycle, all bad
    assert not rig.core.commanding(rig.t)
    rig.run_until(lambda: rig.sim.firmware.state != p.State.ENABLED, "target leaves ENABLED")


def test_malformed_burst_from_the_bus_is_detected(rig: Rig) -> None:
    rig.enable_and_hold(0.0)
    rig.run_for(0.1)
    intruder = FastVirtualBus(channel=rig.channel)
    try:
        for _ in range(rig.core.config.malformed_limit + 5):  # feedback ids, wrong length
            intruder.send(can.Message(arbitration_id=p.ID_FEEDBACK[0], data=b"\x01\x02"))
        n = rig.run_until(
            lambda: bool(rig.core.faults & BridgeFault.MALFORMED_BURST), "MALFORMED_BURST"
        )
    finally:
        intruder.shutdown()
    assert n == 1  # all in the cycle that read them
    assert not rig.core.commanding(rig.t)
    rig.run_until(lambda: rig.sim.firmware.state != p.State.ENABLED, "target leaves ENABLED")


def test_reboot_is_detected_and_blocks_enable_until_reset(rig: Rig) -> None:
    rig.enable_and_hold(0.0)
    rig.run_for(0.2)
    rig.sim.reboot()
    rig.run_until(lambda: bool(rig.core.faults & BridgeFault.TARGET_REBOOTED), "TARGET_REBOOTED")
    assert not rig.core.commanding(rig.t)
    # A reset sent while the target still boots is ignored by it: wait until it is up (IDLE,
    # REBOOTED set), then acknowledge.
    rig.run_until(lambda: rig.sim.firmware.state == p.State.IDLE, "target IDLE after reboot")
    rig.run_for(0.05)
    with pytest.raises(BridgeError, match="reset first"):  # not before the reboot is acknowledged
        rig.core.request_mode(p.Mode.ENABLE)
    rig.core.reset()
    rig.run_until(
        lambda: rig.core.target_status is not None and not rig.core.target_status.faults,
        "REBOOTED acknowledged",
    )
    rig.core.request_mode(p.Mode.ENABLE)
    rig.run_until(lambda: rig.target_state == p.State.ENABLED, "target ENABLED again")


def test_estop_latches(rig: Rig) -> None:
    rig.enable_and_hold(0.0)
    rig.core.request_mode(p.Mode.ESTOP)
    rig.run_until(lambda: rig.target_state == p.State.ESTOP, "target ESTOP", 0.5)
    rig.core.request_mode(p.Mode.ENABLE)
    rig.run_for(0.1)
    assert rig.target_state == p.State.ESTOP  # latched: ENABLE alone does not release it
    rig.core.reset()
    rig.run_until(lambda: rig.target_state == p.State.IDLE, "target IDLE after reset")


# ---------------------------------------------------------------------- a flood of forged frames
#: the ids of the target's frames: feedback 0x200-0x205, status 0x280, effort 0x281
TARGET_IDS = (*p.ID_FEEDBACK, p.ID_STATUS, p.ID_EFFORT)
N_FORGED, PER_CYCLE = 100_000, 10  # 5,000 frames/s at 500 Hz: 20 s (simulated)


def forged(n: int, seed: int = 13) -> Iterator[tuple[int, bytes]]:
    """Random frames as test/test_forged_feedback.py floods the live rig with: random payloads of
    random length, 9 in 10 on the target's ids."""
    rng = random.Random(seed)
    for _ in range(n):
        arb = rng.choice(TARGET_IDS) if rng.random() < 0.9 else rng.randrange(0x800)
        yield arb, bytes(rng.randrange(256) for _ in range(rng.randrange(9)))


def flood(rig: Rig, n: int = N_FORGED) -> list[DriveState]:
    """``n`` forged frames on the rig's bus, ``PER_CYCLE`` a cycle, each cycle's split at random
    around the target's frames (so forged and genuine frames interleave on both sides); the
    drive states published meanwhile."""
    rng = random.Random(5)
    frames = forged(n)
    intruder = FastVirtualBus(channel=rig.channel, receive_own_messages=False)
    first = len(rig.states)
    try:
        for _ in range(n // PER_CYCLE):
            k = rng.randrange(PER_CYCLE + 1)
            for i, (arb, data) in enumerate(itertools.islice(frames, PER_CYCLE)):
                if i == k:
                    rig.step()
                intruder.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
            if k == PER_CYCLE:
                rig.step()
    finally:
        intruder.shutdown()
    return rig.states[first:]


def _decodes(arb: int, data: bytes) -> bool:
    try:
        p.decode(arb, data)
    except p.ProtocolError:
        return False
    return True


def same(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    """Equal float sequences, NaN equal to NaN (efforts before the first report)."""
    return all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b, strict=True))


def test_a_flood_of_forged_frames_leaves_the_drive_states_as_they_were(c_rig: Rig) -> None:
    """The target stands still (not enabled, brake on), so its true drive states do not change:
    any state published during the flood that differs carried a forged frame, one that passed
    the CRC (26 of these 100,000 decode: the right length, and 1 in 256 by chance), the counter
    and the plausibility checks. None may. Afterwards the genuine feedback gives exactly the
    positions of before, and the target's boot count is the true one (no forged status taken)."""
    rig = c_rig
    rig.run_until(lambda: rig.target_state == p.State.IDLE, "target IDLE")
    rig.run_for(0.2)
    true = rig.states[-1]
    during = flood(rig)
    forged_states = [
        s
        for s in during
        if s.positions != true.positions
        or s.velocities != true.velocities
        or not same(s.efforts, true.efforts)
    ]
    passed = sum(1 for arb, data in forged(N_FORGED) if _decodes(arb, data))
    assert passed > 10  # the flood does carry frames that pass the CRC
    assert len(during) > 5000 and forged_states == [], (len(forged_states), len(during))
    st = rig.core.stats
    dropped = st.rx_malformed + st.rx_implausible + st.rx_counter_errors
    assert dropped > 0.8 * N_FORGED, vars(st)  # it saw the flood, and counted what it dropped
    rig.run_for(1.0)  # genuine frames only from here
    assert all(s.positions == true.positions for s in rig.states[-50:])
    assert rig.core.target_status is not None and rig.core.target_status.boot_count == 1


def test_a_flood_with_the_loop_enabled_ends_in_a_safe_stop(c_rig: Rig) -> None:
    """The same flood with the PD holding and the target ENABLED: the bridge reports the flood
    (MALFORMED_BURST, within a cycle or two) and stops commanding, the target brakes, no forged
    frame shows in a drive state (the platform holds still), and afterwards the positions are
    those of before."""
    rig = c_rig
    rig.enable_and_hold(0.0)
    rig.run_for(0.5)
    before = rig.states[-1].positions
    during = flood(rig)
    worst = max(max(abs(a - b) for a, b in zip(s.positions, before, strict=True)) for s in during)
    fastest = max(abs(v) for s in during for v in s.velocities)
    assert len(during) > 5000 and worst < 2e-3 and fastest < 0.5, (len(during), worst, fastest)
    assert rig.core.faults & BridgeFault.MALFORMED_BURST, rig.core.fault_reasons
    assert not rig.core.commanding(rig.t) and rig.target_state != p.State.ENABLED
    assert rig.core.stats.rx_malformed > N_FORGED // 2, vars(rig.core.stats)
    rig.run_for(1.0)
    after = max(abs(a - b) for a, b in zip(rig.states[-1].positions, before, strict=True))
    assert after < 2e-3, after
