"""Bridge (BridgeRunner + BridgeCore) and target_sim in one process on a python-can virtual bus.

Real time, real threads, no ROS: the runner's threads and the target's loop exchange frames at
500 Hz and lose none, the drive states reach the callback, and the runner's read paths (late
sets, backlogs, frames from before the start, its scheduling) do what they say. What the
exchange achieves in time (holding every axis, each fault detected within its cycles and ending
in a safe state) is measured on the simulated clock, in test_bridge_lockstep.py: here only
counts and the order of events are checked, with generous deadlines, so that a loaded machine
(a stalled thread delays frames, it never loses them) cannot fail them.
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
from hexa_hil_bridge.bridge_core import BridgeConfig, BridgeCore, DriveState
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
    #: every target state the target's status frames said, in order (a stall can make ENABLED
    #: last one frame only: the newest status alone could miss it)
    said: list[p.State] = field(default_factory=list)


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

    def on_frame(msg: can.Message, rx: bool) -> None:
        if rx and msg.arbitration_id == p.ID_STATUS:
            try:
                holder["rig"].said.append(p.decode(p.ID_STATUS, msg.data).state)  # type: ignore[union-attr]
            except p.ProtocolError:
                pass

    runner = BridgeRunner(bus_host, core, on_state=on_state, on_frame=on_frame)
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
    wait_for(lambda: target_state(rig) == p.State.IDLE, 30.0, "target IDLE")
    # After boot the target holds REBOOTED until the host acknowledges it with a reset.
    assert rig.core.target_status is not None
    assert rig.core.target_status.faults & p.Fault.REBOOTED
    with rig.runner.lock:
        rig.core.reset()
    wait_for(
        lambda: rig.core.target_status is not None and not rig.core.target_status.faults,
        30.0,
        "REBOOTED acknowledged",
    )
    q0 = list(rig.states[-1].positions)
    rig.targets = [q + math.radians(offset_deg) * (1 if k % 2 else -1) for k, q in enumerate(q0)]
    with rig.runner.lock:
        rig.core.request_mode(p.Mode.ENABLE)
    wait_for(lambda: p.State.ENABLED in rig.said, 30.0, "target ENABLED")
    return rig.targets


def test_two_seconds_in_real_time_lose_no_frame(rig: Rig) -> None:
    enable_and_hold(rig)
    time.sleep(2.0)
    n = len(rig.states)
    assert n > 0 and rig.states[-1].positions  # the states reached the callback
    rig.sim.stop()
    rig.runner.stop()  # sends the final DISABLE; the receive thread has taken every frame
    fw = rig.sim.firmware
    st = rig.core.stats
    # Zero lost frames both ways: every target frame reached the host ...
    assert st.rx_frames == rig.sim.frames_sent
    pending = 0
    while rig.sim.bus.recv(0.0) is not None:
        pending += 1
    # ... and every host frame reached the target (those sent after it stopped still wait).
    assert rig.sim.frames_received + rig.sim.held_frames + pending == st.tx_frames
    assert sum(fw.rejections.values()) == 0, fw.rejections
    assert st.rx_malformed == 0 and st.rx_counter_errors == 0
    assert st.rx_feedback == 6 * st.states_published
    boot_cycles = round(fw.config.boot_time * 500) + 1
    assert st.states_published >= fw.cycle - boot_cycles
    # Deadline misses are possible on a loaded machine; they delay frames, never lose them.
    print(f"target missed {rig.sim.stats.missed} cycles, bridge overran {rig.runner.loop_overruns}")


def test_the_target_enables_under_the_runner_and_brakes_when_commands_stop(rig: Rig) -> None:
    """The sequence through the runner's threads: ENABLED under the PD's commands, then none:
    the target's watchdog trips (COMMAND_TIMEOUT) and it brakes. (Within how long: lockstep.)"""
    enable_and_hold(rig, 0.0)
    rig.targets = None
    wait_for(lambda: target_state(rig) == p.State.FAULT, 30.0, "target FAULT")
    assert rig.sim.firmware.faults_word & p.Fault.COMMAND_TIMEOUT
    wait_for(lambda: bool(rig.states[-1].flags[0] & p.AxisFlag.BRAKE), 30.0, "brake flag")


@pytest.mark.parametrize("old_frames", [False, True])
def test_feedback_sets_that_arrive_late_are_decoded_but_not_published(old_frames: bool) -> None:
    """A set whose frame is more than ``late_state_cycles`` old when the receive thread gets to
    it is not handed on (newer ones are queued behind it); fresh ones are.
    ``preserve_timestamps`` on the target's bus keeps the frames' own timestamp: each cycle's
    time, here 1 s ago (old)."""
    ch = f"hexa_bridge_late_{os.getpid()}_{next(_channels)}"
    bus_host = can.Bus(interface="virtual", channel=ch)
    bus_target = can.Bus(interface="virtual", channel=ch, preserve_timestamps=old_frames)
    sim = TargetSim(bus_target, TargetConfig())
    core = BridgeCore(BridgeConfig())
    got: list[DriveState] = []
    # late after 250 cycles (0.5 s) here, not the default 5: the old sets are 1 s old, the fresh
    # ones stay fresh through any stall of this process short of half a second
    runner = BridgeRunner(
        bus_host, core, on_state=lambda s, _t: got.append(s), late_state_cycles=250.0
    )
    runner.start()
    try:
        for _ in range(20):
            sim.step(cycle_time=time.time() - 1.0)
            time.sleep(0.002)
        wait_for(lambda: core.stats.rx_frames >= sim.frames_sent, 30.0, "every frame read")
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
        wait_for(lambda: core.stats.tx_frames >= 5, 30.0, "frames sent")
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
