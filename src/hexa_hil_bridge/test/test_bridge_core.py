"""BridgeCore (the host side of the protocol) without ROS and without a bus."""

from __future__ import annotations

import math
import random

import pytest

from hexa_hil_bridge import protocol as p
from hexa_hil_bridge.bridge_core import (
    CAN_ERR_BUSOFF,
    CAN_ERR_CRTL,
    CAN_ERR_CRTL_TX_PASSIVE,
    BridgeConfig,
    BridgeCore,
    BridgeError,
    BridgeFault,
)

DT = 0.002


def feedback_frames(counter: int, counts: list[int], vel: float = 0.0) -> list[tuple[int, bytes]]:
    return [
        p.encode(p.Feedback(a, counter, p.AxisFlag.ENABLED, p.wrap_position(counts[a]), vel))
        for a in range(6)
    ]


def status_frame(counter: int, state: p.State = p.State.IDLE, boot: int = 1) -> tuple[int, bytes]:
    return p.encode(p.Status(counter, state, p.Fault(0), 0, 0, 0, boot))


def ids(frames: list[tuple[int, bytes]]) -> list[int]:
    return [f[0] for f in frames]


@pytest.fixture
def core() -> BridgeCore:
    c = BridgeCore(BridgeConfig())
    c.activate()
    return c


def run(core: BridgeCore, t0: float, cycles: int, feed: bool = True) -> list[list[int]]:
    """Step the core, feeding a complete feedback set every cycle; returns sent ids per cycle."""
    out = []
    for k in range(cycles):
        t = t0 + k * DT
        if feed:
            for arb, data in feedback_frames(k % 16, [1000 * (a + 1) for a in range(6)]):
                core.on_frame(arb, data, t)
        out.append(ids(core.cycle(t)))
    return out


def test_config_is_validated() -> None:
    with pytest.raises(BridgeError, match="cycle_hz"):
        BridgeConfig(cycle_hz=0.0)
    with pytest.raises(BridgeError, match="max_effort"):
        BridgeConfig(max_effort=40.0)
    with pytest.raises(BridgeError, match="silent_cycles"):
        BridgeConfig(silent_cycles=0)


def test_heartbeat_rate_and_no_commands_until_enabled(core: BridgeCore) -> None:
    sent = run(core, 0.0, 100)  # 0.2 s
    hb = sum(i.count(p.ID_HEARTBEAT) for i in sent)
    assert 10 <= hb <= 11  # every 20 ms
    assert not any(p.ID_COMMAND[0] in i for i in sent)
    # Enabled but no effort command yet: still no HOST_CMD frames.
    core.request_mode(p.Mode.ENABLE)
    sent = run(core, 0.2, 10)
    assert sent[0].count(p.ID_HEARTBEAT) == 1  # the mode change goes out at once
    assert not any(p.ID_COMMAND[0] in i for i in sent)


def test_commands_flow_while_fresh_and_stop_when_stale(core: BridgeCore) -> None:
    core.request_mode(p.Mode.ENABLE)
    efforts = [0.1, -0.2, 0.3, -0.4, 0.5, -0.6]
    core.set_command(efforts, 0.0)
    frames = core.cycle(0.0)
    cmds = [f for f in frames if f[0] in p.ID_COMMAND]
    assert ids(cmds) == list(p.ID_COMMAND)
    a, b = (p.decode(*f) for f in cmds)
    assert isinstance(a, p.Command) and isinstance(b, p.Command)
    assert a.counter == b.counter
    assert list(a.efforts) + list(b.efforts) == pytest.approx(efforts, abs=5e-4)
    # Counters roll per cycle.
    nxt = [p.decode(*f) for f in core.cycle(DT) if f[0] == p.ID_COMMAND[0]][0]
    assert isinstance(nxt, p.Command) and nxt.counter == p.next_counter(a.counter)
    # After command_timeout (50 ms) without a new command, commanding stops.
    late = ids(core.cycle(0.0 + 0.051))
    assert p.ID_COMMAND[0] not in late and p.ID_COMMAND[1] not in late


@pytest.mark.parametrize(
    "bad",
    [
        [0.0] * 5, [0.0] * 7, [math.nan] + [0.0] * 5, [31.0] + [0.0] * 5, ["x"] * 6, None,
        [0.0] * 5 + [-math.inf], [0.0] * 5 + [-30.001],
    ],
)  # fmt: skip
def test_malformed_commands_are_rejected_and_change_nothing(core: BridgeCore, bad: object) -> None:
    core.request_mode(p.Mode.ENABLE)
    core.set_command([0.1] * 6, 0.0)
    with pytest.raises(BridgeError):
        core.set_command(bad, 0.001)  # type: ignore[arg-type]
    assert core.stats.commands_rejected == 1
    cmd = [p.decode(*f) for f in core.cycle(0.002) if f[0] == p.ID_COMMAND[0]][0]
    assert isinstance(cmd, p.Command) and cmd.efforts == pytest.approx((0.1,) * 3, abs=5e-4)


def test_a_command_at_the_limit_is_taken_and_one_beyond_names_its_drive(core: BridgeCore) -> None:
    limit = core.config.max_effort
    core.set_command([limit, -limit, 0, 1, -1.5, 2], 0.0)  # ints are numbers
    assert core._efforts == (limit, -limit, 0.0, 1.0, -1.5, 2.0)
    assert core.stats.commands_rejected == 0
    with pytest.raises(BridgeError, match=r"effort of drive_b3 = -inf must be finite"):
        core.set_command([0.0] * 5 + [-math.inf], 0.001)


def test_feedback_sets_and_unwrapping() -> None:
    # Axis 0 turns forward through several 20-bit wraps (one turn each) at 1000 rad/s, the
    # fastest plausible speed configurable; the state stays continuous.
    # (no consistency check: the wire velocity cannot say 1000 rad/s)
    core = BridgeCore(BridgeConfig(max_drive_speed=1000.0, max_drive_acceleration=0.0))
    core.activate()
    step = 330_000  # counts per cycle: 1.98 rad in 2 ms
    prev = None
    for k in range(251):
        j = max(k - 1, 0)  # frames 0 and 1 the same: frame 0 waits for 1, which starts the axes
        counts = [j * step, 0, 0, 0, 0, -j * step]
        states = [core.on_frame(a, d, k * DT) for a, d in feedback_frames(k % 16, counts)]
        assert all(s is None for s in states[:5])
        s = states[5]
        if k == 0:  # an axis starts with two consecutive frames: the first waits
            assert s is None and core.stats.rx_counter_errors == 0
            continue
        assert s is not None
        assert s.positions[0] == pytest.approx(p.counts_to_rad(j * step))
        assert s.positions[5] == pytest.approx(p.counts_to_rad(-j * step))
        if prev is not None:
            assert s.stamp > prev
        prev = s.stamp
    assert core.stats.states_published == 250 and core.stats.rx_implausible == 0


def test_repeated_target_frames_are_ignored(core: BridgeCore) -> None:
    for counter in (2, 3):
        for arb, data in feedback_frames(counter, [5] * 6):
            core.on_frame(arb, data, 0.0)
    assert core.stats.states_published == 1
    assert core.on_frame(*feedback_frames(3, [5] * 6)[0], 0.001) is None
    assert core.stats.rx_counter_errors == 1


def test_target_silent_ends_commanding_until_reset(core: BridgeCore) -> None:
    core.request_mode(p.Mode.ENABLE)
    run(core, 0.0, 5)
    t = 5 * DT
    core.set_command([0.0] * 6, t)
    detected = None
    for k in range(10):  # the target goes silent
        core.set_command([0.0] * 6, t + k * DT)
        frames = core.cycle(t + k * DT)
        if core.faults:
            detected = k
            assert p.ID_COMMAND[0] not in ids(frames)
            break
    assert detected is not None and detected <= core.config.silent_cycles + 1
    assert core.faults & BridgeFault.TARGET_SILENT
    assert core.mode == p.Mode.DISABLE
    with pytest.raises(BridgeError, match="reset first"):
        core.request_mode(p.Mode.ENABLE)
    # Feedback comes back: the fault stays latched until an explicit reset.
    run(core, 1.0, 3)
    assert core.faults
    core.reset()
    frames = core.cycle(1.01)
    hb = [p.decode(*f) for f in frames if f[0] == p.ID_HEARTBEAT]
    assert hb and isinstance(hb[0], p.Heartbeat) and hb[0].mode == p.Mode.FAULT_RESET
    core.request_mode(p.Mode.ENABLE)


def test_error_frames_raise_bus_faults(core: BridgeCore) -> None:
    core.on_frame(
        CAN_ERR_CRTL, bytes([0, CAN_ERR_CRTL_TX_PASSIVE, 0, 0, 0, 0, 0, 0]), 0.0, is_error=True
    )
    assert core.faults & BridgeFault.ERROR_PASSIVE
    core.on_frame(CAN_ERR_BUSOFF, bytes(8), 0.0, is_error=True)
    assert core.faults & BridgeFault.BUS_OFF
    assert core.stats.rx_error_frames == 2
    core2 = BridgeCore()
    core2.activate()
    core2.on_bus_state("ERROR")
    assert core2.faults & BridgeFault.BUS_OFF


def test_malformed_burst(core: BridgeCore) -> None:
    for k in range(core.config.malformed_limit):
        core.on_frame(0x7FF, b"\x00", k * 0.01)
    assert not core.faults
    core.on_frame(0x7FF, b"\x00", 0.5)
    assert core.faults & BridgeFault.MALFORMED_BURST
    assert core.stats.rx_malformed == core.config.malformed_limit + 1


def test_reboot_is_detected(core: BridgeCore) -> None:
    for k in range(3):
        core.on_frame(*status_frame(k, boot=4), k * 0.04)
    assert not core.faults and core.target_status is not None
    assert core.target_status.counter == 1  # a status frame counts once the next continues it
    # the rebooted target's counters start again at 0: a few frames to resynchronise
    for k in range(6):
        core.on_frame(*status_frame(k, boot=5), 0.12 + k * 0.04)
        if core.faults:
            break
    assert core.faults & BridgeFault.TARGET_REBOOTED and k <= 4


def test_a_forged_status_or_effort_frame_is_never_taken(core: BridgeCore) -> None:
    """A frame whose CRC passed and whose counter fits, between two genuine ones: its counter
    clashes with the genuine frame after it, so it is dropped (the genuine one before it too)."""
    fb = iter(range(1000))

    def efforts(_t: float) -> tuple[float, ...]:
        k = next(fb)
        s = [core.on_frame(a, d, k * DT) for a, d in feedback_frames(k % 16, [0] * 6)][-1]
        assert s is not None
        return s.efforts

    for a, d in feedback_frames(15, [0] * 6):  # (each axis starts with two frames)
        core.on_frame(a, d, -DT)
    genuine = [p.encode(p.Effort(k, (0.5,) * 6)) for k in range(8)]
    t = 0.0
    for k in range(3):
        core.on_frame(*genuine[k], t)
        t += 0.04
    assert efforts(t) == (0.5,) * 6  # genuine frame 1, confirmed by 2
    for forged_counter in (3, 4, 5):  # 1, 2 or 3 ahead of the last genuine one (2)
        core.on_frame(*p.encode(p.Effort(forged_counter, (9.9,) * 6)), t)
        assert efforts(t) == (0.5,) * 6
        for k in range(3, 8):
            core.on_frame(*genuine[k], t)
            t += 0.04
            assert efforts(t) == (0.5,) * 6
        genuine = [p.encode(p.Effort((k + 8) % 16, (0.5,) * 6)) for k in range(8)]
        core.on_frame(*genuine[0], t)
    for k, boot in ((0, 1), (1, 1), (2, 9), (2, 1), (3, 1), (4, 1)):  # (2, 9): forged
        core.on_frame(*status_frame(k, boot=boot), t)
        t += 0.04
    assert not core.faults and core.target_status is not None
    assert core.target_status.boot_count == 1 and core.target_status.counter == 3


def test_random_frames_never_crash_and_never_command() -> None:
    core = BridgeCore(BridgeConfig(malformed_limit=10**5))
    core.activate()
    rng = random.Random(5)
    n = 100_000
    for k in range(n):
        arb = rng.randrange(0x800)
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
        core.on_frame(arb, data, k * 1e-5)
    st = core.stats
    assert st.rx_frames == n
    # (an implausible feedback frame is counted as feedback and as malformed)
    accounted = (
        st.rx_malformed - st.rx_implausible + st.rx_host_ids + st.rx_counter_errors + st.rx_feedback
    )
    assert accounted <= n
    assert st.rx_malformed > 0.95 * n
    # Nothing there can make the bridge command: mode is still DISABLE and no efforts are set.
    assert core.mode == p.Mode.DISABLE
    assert not any(f[0] in p.ID_COMMAND for f in core.cycle(1.0))


def test_deactivate_sends_a_final_disable(core: BridgeCore) -> None:
    core.request_mode(p.Mode.ENABLE)
    frames = core.deactivate()
    assert len(frames) == 1
    hb = p.decode(*frames[0])
    assert isinstance(hb, p.Heartbeat) and hb.mode == p.Mode.DISABLE
    assert core.cycle(0.1) == []


def test_implausible_position_steps_count_as_malformed(core: BridgeCore) -> None:
    # 1 cycle = 2 ms; 50 rad/s allows ~0.1 rad (~16.7k counts) per frame, doubled for one lost.
    vel = p.counts_to_rad(1000) / DT  # 1000 counts a cycle, and the velocity says so
    for k in range(3):
        for arb, data in feedback_frames(k, [1000 * k] * 6, vel):
            core.on_frame(arb, data, k * DT)
    assert core.stats.rx_implausible == 0 and core.stats.states_published == 2
    jump = [3000, 3000, 3000, 3000, 3000, 3000 + (1 << 18)]  # one flipped high bit on axis 5
    for arb, data in feedback_frames(3, jump, vel):
        core.on_frame(arb, data, 3 * DT)
    assert core.stats.rx_implausible == 1 and core.stats.rx_malformed == 1


def test_feedback_the_motion_cannot_explain_is_dropped(core: BridgeCore) -> None:
    """Within max_drive_speed, but against the last frame of the axis: a velocity jump beyond
    max_drive_acceleration (1000 rad/s², 2 rad/s a cycle), or a position step the two
    velocities do not explain."""
    vel = 3.0
    step = p.rad_to_counts(vel * DT)
    for k in range(3):
        for arb, data in feedback_frames(k, [step * k] * 6, vel):
            core.on_frame(arb, data, k * DT)
    assert core.stats.states_published == 2
    a, good = feedback_frames(3, [step * 3] * 6, vel)[0]
    for bad_counts, bad_vel in ((3 * step, vel + 2.1), (3 * step + 2000, vel), (2 * step, vel)):
        arb, data = feedback_frames(3, [bad_counts] * 6, bad_vel)[0]
        core.on_frame(arb, data, 3 * DT)
    assert core.stats.rx_implausible == 3 and core.stats.rx_feedback == 12
    for arb, data in [(a, good)] + feedback_frames(3, [step * 3] * 6, vel + 1.9)[1:]:
        core.on_frame(arb, data, 3 * DT)  # a change of 1.9 rad/s is allowed
    assert core.stats.rx_implausible == 3 and core.stats.states_published == 3
    off = BridgeCore(BridgeConfig(max_drive_acceleration=0.0))  # the check turned off
    for k in range(3):
        for arb, data in feedback_frames(k, [step * k] * 6, vel + 5.0 * k):
            off.on_frame(arb, data, k * DT)
    assert off.stats.rx_implausible == 0 and off.stats.states_published == 2


def test_bus_load_counts_worst_case_bits(core: BridgeCore) -> None:
    from hexa_hil_bridge.bridge_core import frame_bits

    assert (frame_bits(8), frame_bits(6), frame_bits(3)) == (135, 115, 85)  # docs/protocol.md
    core.request_mode(p.Mode.ENABLE)
    core.set_command([0.0] * 6, 0.0)
    frames = core.cycle(0.0)  # heartbeat (DLC 3) + two commands (DLC 8)
    assert core.stats.tx_bits == 85 + 2 * 135 and len(frames) == 3
    for arb, data in feedback_frames(0, [0] * 6):
        core.on_frame(arb, data, 0.0)
    assert core.stats.rx_bits == 6 * 115


def test_an_implausible_frame_never_reaches_the_multi_turn_count(core: BridgeCore) -> None:
    """Issue 14 (1): a forged feedback frame (a 954 rad jump) is dropped and counted; the
    genuine frames after it read the true positions, not positions shifted by whole turns."""
    true = [1000, 2000, 3000, 0, 5, 70_000]
    for k in range(5):
        for a, d in feedback_frames(k, true):
            core.on_frame(a, d, k * DT)
    assert core.last_state is not None
    # two forged sets (with a valid CRC), 3/8 and then 6/8 of a turn away: each step below half
    # the wire range, so an unwrapper that took them would be a turn off afterwards
    before = core.stats.rx_implausible + core.stats.rx_counter_errors
    for k, off in ((5, 0x60000), (6, 0xC0000)):
        forged = [c + off for c in true]
        states = [core.on_frame(a, d, k * DT) for a, d in feedback_frames(k, forged)]
        assert states == [None] * 6
    # the first set as implausible, the second (2 ahead of the last taken) held, then dropped
    assert core.stats.rx_implausible + core.stats.rx_counter_errors == before + 12
    for k in range(7, 10):
        s = [core.on_frame(a, d, k * DT) for a, d in feedback_frames(k, true)][-1]
    assert s is not None and s.positions == pytest.approx([p.counts_to_rad(c) for c in true])


def test_a_resync_rebuilds_a_moved_multi_turn_count(core: BridgeCore) -> None:
    """Forged frames that each look plausible and carry a valid CRC can walk a count away;
    resync_positions re-reads the positions from the wire values: the angles within the turn,
    as at start-up."""
    core = BridgeCore(BridgeConfig(max_drive_acceleration=0.0))  # the walk: no velocities
    core.activate()
    true = [123_456, 0, 400_000, 0, 0, 1_000_000]
    t = 0.0
    for k in range(3):
        for a, d in feedback_frames(k, true):
            core.on_frame(a, d, t)
        t += DT
    walked = list(true)
    for k in range(3, 3 + 64):  # 2^14 counts a step (49 rad/s), 2^20 in all: a turn up
        walked[0] += 1 << 14
        for a, d in feedback_frames(k % 16, walked):
            core.on_frame(a, d, t)
        t += DT
    k = 3 + 64
    for _ in range(3):  # genuine frames again: the same wire values, a turn off
        s = [core.on_frame(a, d, t) for a, d in feedback_frames(k % 16, true)][-1]
        k, t = k + 1, t + DT
    assert s is not None
    assert s.positions[0] == pytest.approx(p.counts_to_rad(true[0] + (1 << 20)))
    core.request_mode(p.Mode.ENABLE)
    with pytest.raises(BridgeError, match="only while disabled"):
        core.resync_positions()
    core.request_mode(p.Mode.DISABLE)
    core.resync_positions()
    for _ in range(2):
        s = [core.on_frame(a, d, t) for a, d in feedback_frames(k % 16, true)][-1]
        k, t = k + 1, t + DT
    assert s is not None and s.positions == pytest.approx([p.counts_to_rad(c) for c in true])


def test_a_feedback_counter_off_by_more_than_one_waits_for_the_next_frame(
    core: BridgeCore,
) -> None:
    """A frame one ahead of the last taken on its axis is taken; any other (frames lost, a
    reboot, or a forged frame that passed the CRC) waits: the next frame, if one ahead of it,
    is taken. A forged frame never is: the genuine frame after it is not one ahead of it."""
    counts = [1000] * 6
    fb = core.stats

    def one(counter: int, t: float) -> None:
        a, d = feedback_frames(counter, counts)[0]
        core.on_frame(a, d, t)

    one(0, 0.000)  # the axis starts: waits
    one(1, 0.002)  # taken
    assert (fb.rx_feedback, fb.rx_counter_errors) == (1, 0)
    one(3, 0.004)  # one lost: waits
    one(4, 0.006)  # taken
    assert (fb.rx_feedback, fb.rx_counter_errors) == (2, 1)
    one(4, 0.007)  # repeated: dropped
    one(7, 0.007)  # forged (3 ahead): waits
    one(5, 0.008)  # the genuine one: taken, the forged one forgotten
    one(6, 0.010)
    assert (fb.rx_feedback, fb.rx_counter_errors) == (4, 3)
    one(12, 0.040)  # after an outage of 30 ms (the counter may have wrapped): waits
    one(13, 0.042)
    assert (fb.rx_feedback, fb.rx_counter_errors) == (5, 3)
    core.frames_dropped()  # the runner dropped a backlog: the next frame waits too
    one(14, 0.044)
    one(15, 0.046)
    assert (fb.rx_feedback, fb.rx_counter_errors) == (6, 3)
