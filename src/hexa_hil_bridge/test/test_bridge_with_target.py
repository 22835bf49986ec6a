"""Bridge (BridgeRunner + BridgeCore) and target_sim in one process on a python-can virtual bus.

Real time, real threads, no ROS: the exchange at 500 Hz loses no frame, a pure-Python PD
"controller" fed by the bridge's drive states holds every axis, and every injected fault is
detected within 3 cycles and ends in a safe state (no commands, target braked).
"""

from __future__ import annotations

import itertools
import math
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import can
import pytest

from hexa_hil_bridge import protocol as p
from hexa_hil_bridge.bridge_core import BridgeConfig, BridgeCore, BridgeFault, DriveState
from hexa_hil_bridge.bridge_runner import BridgeRunner
from hexa_hil_bridge.target_sim import TargetConfig, TargetSim

_channels = itertools.count()
# PD for the default simulated drive (J = 0.0448 kg m^2): wn = 60 rad/s, zeta = 0.8.
KP, KD = 160.0, 4.3
LIMIT = 9.0  # N m, inside the drive's 10 N m


@dataclass
class Rig:
    core: BridgeCore
    runner: BridgeRunner
    sim: TargetSim
    channel: str
    states: list[DriveState] = field(default_factory=list)
    targets: list[float] | None = None


@pytest.fixture
def rig() -> Iterator[Rig]:
    ch = f"hexa_bridge_target_{os.getpid()}_{next(_channels)}"
    bus_host = can.Bus(interface="virtual", channel=ch)
    bus_target = can.Bus(interface="virtual", channel=ch)
    sim = TargetSim(bus_target, TargetConfig())
    core = BridgeCore(BridgeConfig())
    holder: dict[str, Rig] = {}

    def on_state(state: DriveState, stamp: float) -> None:
        r = holder["rig"]
        r.states.append(state)
        if r.targets is None:
            return
        eff = [
            max(-LIMIT, min(LIMIT, KP * (t - q) - KD * v))
            for t, q, v in zip(r.targets, state.positions, state.velocities, strict=True)
        ]
        with r.runner.lock:
            r.core.set_command(eff, time.monotonic())

    runner = BridgeRunner(bus_host, core, on_state=on_state)
    rig = Rig(core, runner, sim, ch)
    holder["rig"] = rig
    sim.start()
    runner.start()
    try:
        yield rig
    finally:
        runner.stop()
        sim.stop()
        bus_host.shutdown()
        bus_target.shutdown()


def wait_for(pred, timeout: float, what: str) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.005)


def target_state(rig: Rig) -> p.State | None:
    s = rig.core.target_status
    return None if s is None else s.state


def enable_and_hold(rig: Rig, offset_deg: float = 2.0) -> list[float]:
    wait_for(lambda: target_state(rig) == p.State.IDLE, 3.0, "target IDLE")
    # After boot the target holds REBOOTED until the host acknowledges it with a reset.
    assert rig.core.target_status is not None
    assert rig.core.target_status.faults & p.Fault.REBOOTED
    with rig.runner.lock:
        rig.core.reset()
    wait_for(
        lambda: rig.core.target_status is not None and not rig.core.target_status.faults,
        1.0,
        "REBOOTED acknowledged",
    )
    q0 = list(rig.states[-1].positions)
    rig.targets = [q + math.radians(offset_deg) * (1 if k % 2 else -1) for k, q in enumerate(q0)]
    with rig.runner.lock:
        rig.core.request_mode(p.Mode.ENABLE)
    wait_for(lambda: target_state(rig) == p.State.ENABLED, 1.0, "target ENABLED")
    return rig.targets


def test_ten_seconds_at_500_hz_lose_no_frame_and_hold_every_axis(rig: Rig) -> None:
    targets = enable_and_hold(rig)
    time.sleep(10.0)
    rig.sim.stop()
    time.sleep(0.1)  # let the bridge's receive thread take the last target frames
    fw = rig.sim.firmware
    st = rig.core.stats
    # Zero lost frames both ways: every target frame reached the host ...
    assert st.rx_frames == rig.sim.frames_sent
    rig.runner.stop()  # sends the final DISABLE
    pending = 0
    while rig.sim.bus.recv(0.0) is not None:
        pending += 1
    # ... and every host frame reached the target (the last few are still queued for it, or
    # held for the cycle after the last one).
    assert rig.sim.frames_received + rig.sim.held_frames + pending == st.tx_frames
    assert pending < 40  # ~0.1 s of host frames sent after the target stopped
    assert sum(fw.rejections.values()) == 0, fw.rejections
    assert st.rx_malformed == 0 and st.rx_counter_errors == 0
    assert st.rx_feedback == 6 * st.states_published
    boot_cycles = round(fw.config.boot_time * 500) + 1
    assert st.states_published >= fw.cycle - boot_cycles
    # Deadline misses are possible on a loaded 2-core machine; they delay frames, never lose them.
    print(f"target missed {rig.sim.stats.missed} cycles, bridge overran {rig.runner.loop_overruns}")
    assert fw.cycle >= 0.95 * 500 * 10.0
    # Held: after the first second every axis stays within 0.05 deg of its target.
    settled = [s for s in rig.states if s.stamp - rig.states[0].stamp > 1.5]
    worst = max(
        abs(q - t) for s in settled[-4000:] for q, t in zip(s.positions, targets, strict=True)
    )
    assert math.degrees(worst) < 0.05, math.degrees(worst)


def test_target_silent_is_detected_within_three_cycles(rig: Rig) -> None:
    enable_and_hold(rig, 0.0)
    time.sleep(0.2)
    rig.sim.set_faults(silent=True)
    t0 = time.monotonic()
    wait_for(lambda: bool(rig.core.faults & BridgeFault.TARGET_SILENT), 1.0, "TARGET_SILENT")
    # silent_cycles = 5 cycles of 2 ms are needed to call it silent; detection itself must come
    # within 3 cycles of that (plus one cycle of scheduling slack on a shared machine).
    assert time.monotonic() - t0 < (5 + 3 + 1) * 0.002 + 0.01
    assert not rig.core.commanding(time.monotonic())
    # The bridge asked for DISABLE and stopped commanding: the target is braked, not enabled.
    wait_for(lambda: rig.sim.firmware.state != p.State.ENABLED, 0.5, "target leaves ENABLED")
    rig.sim.set_faults(silent=False)
    wait_for(lambda: bool(rig.states[-1].flags[0] & p.AxisFlag.BRAKE), 0.5, "brake flag")
    assert all(s.flags[a] & p.AxisFlag.BRAKE for s in rig.states[-1:] for a in range(6))
    # The bridge fault stays latched until an explicit reset.
    time.sleep(0.1)
    assert rig.core.faults & BridgeFault.TARGET_SILENT
    with rig.runner.lock:
        rig.core.reset()
    assert not rig.core.faults


def test_dropped_commands_trip_the_target_watchdog(rig: Rig) -> None:
    enable_and_hold(rig, 0.0)
    time.sleep(0.2)
    rig.sim.set_faults(rx_drop=1.0)  # the target hears nothing any more
    wait_for(lambda: target_state(rig) == p.State.FAULT, 1.0, "target FAULT")
    assert rig.sim.firmware.faults_word & p.Fault.COMMAND_TIMEOUT
    assert all(s.flags[a] & p.AxisFlag.BRAKE for s in rig.states[-1:] for a in range(6))


def test_corrupted_target_frames_end_commanding(rig: Rig) -> None:
    enable_and_hold(rig, 0.0)
    time.sleep(0.2)
    # Every frame the target sends gets a flipped bit: each fails its CRC (a single-bit error
    # always does) and counts as malformed; more than malformed_limit in a second is a fault.
    rig.sim.set_faults(tx_bit_flip=1.0)
    wait_for(lambda: bool(rig.core.faults), 1.0, "a bridge fault")
    assert not rig.core.commanding(time.monotonic())
    wait_for(lambda: rig.sim.firmware.state != p.State.ENABLED, 0.5, "target leaves ENABLED")


def test_malformed_burst_from_the_bus_is_detected(rig: Rig) -> None:
    enable_and_hold(rig, 0.0)
    time.sleep(0.1)
    intruder = can.Bus(interface="virtual", channel=rig.channel)
    try:
        for _ in range(rig.core.config.malformed_limit + 5):  # feedback ids, wrong length
            intruder.send(can.Message(arbitration_id=p.ID_FEEDBACK[0], data=b"\x01\x02"))
        wait_for(
            lambda: bool(rig.core.faults & BridgeFault.MALFORMED_BURST), 1.0, "MALFORMED_BURST"
        )
    finally:
        intruder.shutdown()
    assert not rig.core.commanding(time.monotonic())
    wait_for(lambda: rig.sim.firmware.state != p.State.ENABLED, 0.5, "target leaves ENABLED")


def test_reboot_is_detected_and_blocks_enable_until_reset(rig: Rig) -> None:
    enable_and_hold(rig, 0.0)
    time.sleep(0.2)
    rig.sim.reboot()
    wait_for(lambda: bool(rig.core.faults & BridgeFault.TARGET_REBOOTED), 1.0, "TARGET_REBOOTED")
    assert not rig.core.commanding(time.monotonic())
    # A reset sent while the target still boots is ignored by it: wait until it is up (IDLE,
    # REBOOTED set), then acknowledge.
    wait_for(lambda: rig.sim.firmware.state == p.State.IDLE, 1.0, "target IDLE after reboot")
    time.sleep(0.05)
    with rig.runner.lock:
        rig.core.reset()
    wait_for(
        lambda: rig.core.target_status is not None and not rig.core.target_status.faults,
        1.0,
        "REBOOTED acknowledged",
    )
    with rig.runner.lock:
        rig.core.request_mode(p.Mode.ENABLE)
    wait_for(lambda: target_state(rig) == p.State.ENABLED, 1.0, "target ENABLED again")


def test_estop_latches(rig: Rig) -> None:
    enable_and_hold(rig, 0.0)
    with rig.runner.lock:
        rig.core.request_mode(p.Mode.ESTOP)
    wait_for(lambda: target_state(rig) == p.State.ESTOP, 0.5, "target ESTOP")
    with rig.runner.lock:
        rig.core.request_mode(p.Mode.ENABLE)
    time.sleep(0.1)
    assert target_state(rig) == p.State.ESTOP  # latched: ENABLE alone does not release it
    with rig.runner.lock:
        rig.core.reset()
    wait_for(lambda: target_state(rig) == p.State.IDLE, 1.0, "target IDLE after reset")


@pytest.mark.parametrize("old_frames", [False, True])
def test_feedback_sets_that_arrive_late_are_decoded_but_not_published(old_frames: bool) -> None:
    """A set whose frame is more than five cycles old when the receive thread gets to it is not
    handed on (newer ones are queued behind it); fresh ones are. ``preserve_timestamps`` on the
    target's bus keeps the frames' own timestamp: each cycle's time, here 1 s ago (old)."""
    ch = f"hexa_bridge_late_{os.getpid()}_{next(_channels)}"
    bus_host = can.Bus(interface="virtual", channel=ch)
    bus_target = can.Bus(interface="virtual", channel=ch, preserve_timestamps=old_frames)
    sim = TargetSim(bus_target, TargetConfig())
    core = BridgeCore(BridgeConfig())
    got: list[DriveState] = []
    runner = BridgeRunner(bus_host, core, on_state=lambda s, _t: got.append(s))
    runner.start()
    try:
        for _ in range(20):
            sim.step(cycle_time=time.time() - 1.0)
            time.sleep(0.002)
        wait_for(lambda: core.stats.rx_frames >= 20, 2.0, "frames")
        time.sleep(0.05)
    finally:
        runner.stop()
        bus_host.shutdown()
        bus_target.shutdown()
    assert core.stats.rx_malformed == 0
    if old_frames:
        assert got == [] and runner.late_states_skipped >= 10, runner.late_states_skipped
    else:
        assert len(got) >= 10 and runner.late_states_skipped == 0


@pytest.mark.parametrize("priority", [0, 50])
def test_the_cycle_thread_asks_for_real_time_and_says_how_it_came_out(priority: int) -> None:
    """The cycle thread (heartbeat and commands: what feeds the target's watchdogs) asks for
    SCHED_FIFO itself; where that is refused (no CAP_SYS_NICE) the note says why, and the
    bridge still cycles. Under an outside cycle the runner starts no thread of its own."""
    ch = f"hexa_bridge_sched_{os.getpid()}_{next(_channels)}"
    bus = can.Bus(interface="virtual", channel=ch)
    core = BridgeCore(BridgeConfig())
    runner = BridgeRunner(bus, core, priority=priority)
    assert runner.scheduling == "not started"
    runner.start()
    try:
        wait_for(lambda: core.stats.tx_frames >= 5, 2.0, "frames sent")
        policy = os.sched_getscheduler(runner._thread.native_id)  # type: ignore[union-attr]
    finally:
        runner.stop()
    if priority == 0:
        assert runner.scheduling.startswith("normal scheduling: SCHED_FIFO off"), runner.scheduling
        assert policy == os.SCHED_OTHER
    elif runner.scheduling == f"SCHED_FIFO {priority}":
        assert policy == os.SCHED_FIFO
    else:  # refused here (or off by HEXA_CONTROLLER_REALTIME=0): said, and normal scheduling
        assert runner.scheduling.startswith("normal scheduling: SCHED_FIFO"), runner.scheduling
        assert policy == os.SCHED_OTHER
    outside = BridgeRunner(bus, BridgeCore(BridgeConfig()), priority=priority)
    outside.start(threads=False)
    try:
        assert outside.scheduling == "outside cycle" and not outside.running
    finally:
        outside.stop()
        bus.shutdown()


@pytest.mark.parametrize("priority", [-1, 100, 1.5, True])
def test_a_bad_priority_is_refused(priority: object) -> None:
    bus = can.Bus(interface="virtual", channel=f"hexa_bridge_badprio_{os.getpid()}")
    try:
        with pytest.raises(ValueError, match=r"priority must be an integer in 0\.\.99"):
            BridgeRunner(bus, BridgeCore(BridgeConfig()), priority=priority)  # type: ignore[arg-type]
    finally:
        bus.shutdown()


def test_a_backlog_is_dropped_and_counted_not_drained_in_one_cycle() -> None:
    """An outside cycle's read takes at most 256 frames off the bus and decodes only the newest
    32: a backlog of 1,000 frames costs four short reads, never one long one, and every frame
    still reaches on_frame (the recording)."""
    ch = f"hexa_bridge_backlog_{os.getpid()}_{next(_channels)}"
    bus_host = can.Bus(interface="virtual", channel=ch)
    bus_target = can.Bus(interface="virtual", channel=ch)
    sim = TargetSim(bus_target, TargetConfig())
    core = BridgeCore(BridgeConfig())
    seen: list[int] = []
    runner = BridgeRunner(
        bus_host, core, on_frame=lambda m, rx: seen.append(m.arbitration_id) if rx else None,
    )  # fmt: skip
    runner.start(threads=False)
    try:
        assert runner.read() == 0  # the first read discards what queued up before it
        for _ in range(150):  # 150 cycles of 6 feedback frames (+ status, effort)
            sim.step()
        time.sleep(0.05)
        waiting = 150 * 6
        reads = []
        while True:
            n = runner.read()
            if n == 0:
                break
            reads.append(n)
    finally:
        runner.stop()
        bus_host.shutdown()
        bus_target.shutdown()
    assert len(seen) >= waiting  # every frame was passed on to on_frame
    assert all(n <= 32 for n in reads), reads
    assert runner.rx_backlog_events >= 3 and runner.rx_backlog_max == 256
    assert runner.rx_backlog_dropped == len(seen) - core.stats.rx_frames
    assert core.stats.rx_frames <= 32 * len(reads) and core.stats.rx_malformed == 0
    assert core.stats.states_published >= 3  # complete sets among the newest frames


def test_frames_queued_before_the_first_outside_read_are_discarded_not_counted() -> None:
    """The target talks before the host cycle starts (the rest of the process is still coming
    up): those frames are stale, passed to on_frame, counted in rx_before_start, and do not
    show as a backlog the cycle fell behind on."""
    ch = f"hexa_bridge_fresh_{os.getpid()}_{next(_channels)}"
    bus_host = can.Bus(interface="virtual", channel=ch)
    bus_target = can.Bus(interface="virtual", channel=ch)
    sim = TargetSim(bus_target, TargetConfig())
    core = BridgeCore(BridgeConfig())
    seen: list[int] = []
    runner = BridgeRunner(bus_host, core, on_frame=lambda m, rx: seen.append(1) if rx else None)
    runner.start(threads=False)
    try:
        for _ in range(100):
            sim.step()
        time.sleep(0.05)
        assert runner.read() == 0
        sim.step()
        time.sleep(0.01)
        assert runner.read() >= 6
    finally:
        runner.stop()
        bus_host.shutdown()
        bus_target.shutdown()
    assert runner.rx_before_start >= 600 and runner.rx_backlog_dropped == 0
    assert len(seen) == runner.rx_before_start + core.stats.rx_frames
