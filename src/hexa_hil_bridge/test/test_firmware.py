"""Firmware of the simulated target: state machine, timeouts, rejections, fault injection."""

import itertools
import math
import random

import pytest

from hexa_hil_bridge import protocol as p
from hexa_hil_bridge.firmware import (
    FaultInjection,
    Firmware,
    FirmwareConfig,
    FirmwareConfigError,
)
from hexa_hil_bridge.plant import Plant, PlantParams

S, M, F, A = p.State, p.Mode, p.Fault, p.AxisFlag
DT = 0.002
BOOT_CYCLES = 50  # boot_time 0.1 s


class Host:
    """A minimal host talking straight to a Firmware (no bus): encodes, counts, collects."""

    def __init__(self, fw: Firmware) -> None:
        self.fw = fw
        self.counters = {p.ID_HEARTBEAT: 0, 0x100: 0, 0x101: 0}
        self.sent: list[list[tuple[int, bytes]]] = []

    def _next(self, i):
        self.counters[i] = p.next_counter(self.counters[i])
        return self.counters[i]

    def heartbeat(self, mode, version=p.PROTOCOL_VERSION):
        i, d = p.encode(p.Heartbeat(self._next(p.ID_HEARTBEAT), mode, version))
        return self.fw.receive(i, d)

    def command(self, efforts=(0.0,) * 6, groups=(0, 1)):
        out = []
        for g in groups:
            cmd = p.Command(g, self._next(0x100 + g), tuple(efforts[3 * g : 3 * g + 3]))
            out.append(self.fw.receive(*p.encode(cmd)))
        return out

    def step(self, n=1):
        for _ in range(n):
            self.sent.append(self.fw.step())

    def decoded(self, cycles=None):
        frames = [f for cyc in (self.sent if cycles is None else self.sent[-cycles:]) for f in cyc]
        return [p.decode(i, d) for i, d in frames]

    def run(self, cycles, mode=M.ENABLE, efforts=(0.0,) * 6, heartbeat_every=10, commands=True):
        """Run like a well-behaved host: commands every cycle, heartbeat every 10 cycles."""
        for _ in range(cycles):
            if heartbeat_every and self.fw.cycle % heartbeat_every == 0:
                self.heartbeat(mode)
            if commands:
                self.command(efforts)
            self.step()


def make(config=None, faults=None, **plant_kw):
    plant = Plant(PlantParams(**plant_kw), DT, [0.0] * 6)
    fw = Firmware(plant, config or FirmwareConfig(), faults)
    return fw, Host(fw)


def enabled():
    """A firmware past boot, reboot acknowledged and ENABLED."""
    fw, host = make()
    host.step(BOOT_CYCLES + 1)
    assert fw.state == S.IDLE
    host.heartbeat(M.FAULT_RESET)
    host.step()
    host.heartbeat(M.ENABLE)
    host.command()
    host.step()
    assert fw.state == S.ENABLED and fw.faults_word == 0
    return fw, host


# ---------------------------------------------------------------- state machine


def test_boot_then_idle_with_rebooted_and_boot_count():
    fw, host = make()
    assert fw.state == S.BOOT and fw.boot_count == 1 and fw.faults_word == F.REBOOTED
    assert host.heartbeat(M.ENABLE) == "boot"  # ignored while booting, not a rejection
    host.step(BOOT_CYCLES)
    assert fw.state == S.BOOT
    host.step()
    assert fw.state == S.IDLE and fw.faults_word == F.REBOOTED
    host.step(20)
    statuses = [m for m in host.decoded() if isinstance(m, p.Status)]
    assert statuses[0].state == S.BOOT and statuses[-1].state == S.IDLE
    assert statuses[-1].boot_count == 1 and statuses[-1].faults == F.REBOOTED
    assert fw.rejected == 0 and fw.ignored_in_boot == 1


def test_enable_refused_until_reboot_acknowledged():
    fw, host = make()
    host.step(BOOT_CYCLES + 1)
    host.heartbeat(M.ENABLE)
    host.step()
    assert fw.state == S.IDLE  # REBOOTED set: no enable
    host.heartbeat(M.FAULT_RESET)
    host.step()
    assert fw.state == S.IDLE and fw.faults_word == 0
    host.heartbeat(M.ENABLE)
    host.step()
    assert fw.state == S.ENABLED


def test_enabled_disable_goes_idle_and_brakes():
    fw, host = enabled()
    host.heartbeat(M.DISABLE)
    host.command()
    host.step()
    assert fw.state == S.IDLE and fw.brake and fw.output == [0.0] * 6
    fb = [m for m in host.decoded(1) if isinstance(m, p.Feedback)]
    assert len(fb) == 6 and all(m.flags == A.BRAKE for m in fb)


def test_fault_reset_in_enabled_is_ignored_and_enable_in_fault_is_ignored():
    fw, host = enabled()
    host.heartbeat(M.FAULT_RESET)
    host.command()
    host.step()
    assert fw.state == S.ENABLED
    host.step(12)  # commands stop: watchdog
    assert fw.state == S.FAULT
    for mode in (M.ENABLE, M.DISABLE):
        host.heartbeat(mode)
        host.step()
        assert fw.state == S.FAULT
    host.heartbeat(M.FAULT_RESET)
    host.step()
    assert fw.state == S.IDLE and fw.faults_word == 0
    host.heartbeat(M.ENABLE)
    host.step()
    assert fw.state == S.ENABLED


def test_fault_in_idle_goes_to_fault():
    fw, host = make()
    host.step(BOOT_CYCLES + 1)
    host.heartbeat(M.FAULT_RESET)
    host.step(100)  # heartbeats stop in IDLE: 150 ms timeout
    assert fw.state == S.FAULT and fw.faults_word & F.HEARTBEAT_TIMEOUT
    host.heartbeat(M.FAULT_RESET)  # the heartbeat is back: the cause is gone
    host.step()
    assert fw.state == S.IDLE and fw.faults_word == 0


def test_fault_reset_with_cause_present_keeps_fault():
    fw, host = enabled()
    fw.faults.encoder_noise_axis, fw.faults.encoder_noise_counts = 2, 50_000
    host.run(5)
    assert fw.state == S.FAULT and fw.faults_word & F.ENCODER_FAULT
    host.heartbeat(M.FAULT_RESET)
    host.step()
    assert fw.state == S.FAULT and fw.faults_word & F.ENCODER_FAULT  # noise still there
    fw.faults.encoder_noise_counts = 0
    host.run(int(1.0 / DT) + 2, mode=M.DISABLE)  # ENCODER_FAULT is held for error_window
    host.heartbeat(M.FAULT_RESET)
    host.step()
    assert fw.state == S.IDLE and fw.faults_word == 0


@pytest.mark.parametrize("start", ["IDLE", "ENABLED", "FAULT"])
def test_estop_from_any_state_latches_until_fault_reset(start):
    fw, host = enabled()
    if start == "IDLE":
        host.heartbeat(M.DISABLE)
        host.step()
    elif start == "FAULT":
        host.step(15)
    assert fw.state == S[start]
    host.heartbeat(M.ESTOP)
    host.step()
    assert fw.state == S.ESTOP and fw.faults_word & F.ESTOP and fw.brake
    for mode in (M.ENABLE, M.DISABLE, M.ESTOP):
        host.heartbeat(mode)
        host.command((1.0,) * 6)
        host.step()
        assert fw.state == S.ESTOP and fw.output == [0.0] * 6
    host.heartbeat(M.FAULT_RESET)
    host.step()
    assert fw.state == S.IDLE and fw.faults_word == 0


def test_estop_reset_with_another_cause_goes_to_fault():
    fw, host = enabled()
    fw.set_bus_state(130, 0)
    host.heartbeat(M.ESTOP)
    host.step()
    assert fw.state == S.ESTOP
    host.heartbeat(M.FAULT_RESET)
    host.step()
    assert fw.state == S.FAULT and fw.faults_word == F.BUS_ERROR
    fw.set_bus_state(0, 0)
    host.heartbeat(M.FAULT_RESET)
    host.step()
    assert fw.state == S.IDLE


def test_estop_with_bad_counter_is_still_honoured():
    fw, host = enabled()
    i, d = p.encode(p.Heartbeat(host.counters[p.ID_HEARTBEAT], M.ESTOP))  # repeated counter
    assert fw.receive(i, d) == "counter"
    host.step()
    assert fw.state == S.ESTOP and fw.rejections["counter"] == 1


def test_enable_during_boot_and_from_fault_are_forbidden():
    fw, host = make()
    for _ in range(BOOT_CYCLES):
        host.heartbeat(M.ENABLE)
        host.step()
        assert fw.state == S.BOOT
    fw, host = enabled()
    host.step(15)
    host.heartbeat(M.ENABLE)
    host.step()
    assert fw.state == S.FAULT


# ---------------------------------------------------------------- timeouts


def test_command_watchdog_trips_within_3_cycles_and_zeroes_torque_at_once():
    fw, host = enabled()
    host.run(20, efforts=(2.0,) * 6)
    assert fw.output == [2.0] * 6
    last_command = fw.cycle - 1
    deadline = last_command + round(0.02 / DT)
    while fw.state == S.ENABLED:
        if fw.cycle % 10 == 0:
            host.heartbeat(M.ENABLE)
        host.step()
        assert fw.cycle - 1 <= deadline + 3
    tripped = fw.cycle - 1
    assert deadline <= tripped <= deadline + 3
    assert fw.state == S.FAULT and fw.faults_word == F.COMMAND_TIMEOUT
    assert fw.output == [0.0] * 6 and fw.brake  # in the cycle that detected it
    fb = [m for m in host.decoded(1) if isinstance(m, p.Feedback)]
    assert all(m.flags & A.FAULT and m.flags & A.BRAKE and not m.flags & A.ENABLED for m in fb)


def test_command_watchdog_needs_both_groups():
    fw, host = enabled()
    for _ in range(15):
        host.command(groups=(0,))  # HOST_CMD_B missing
        host.step()
    assert fw.state == S.FAULT and fw.faults_word & F.COMMAND_TIMEOUT


def test_an_orderly_stop_leaves_the_target_idle_without_a_fault():
    """The host disables the drives, then stops its heartbeats: no HEARTBEAT_TIMEOUT (the
    watchdog guards a host that asks for something), from ENABLED as from IDLE."""
    fw, host = enabled()
    host.run(30)
    host.heartbeat(M.DISABLE)
    host.step()
    assert fw.state == S.IDLE
    host.step(200)  # 0.4 s of silence: more than twice the heartbeat timeout
    assert fw.state == S.IDLE and fw.faults_word == 0 and fw.output == [0.0] * 6
    host.heartbeat(M.ENABLE)  # the host is back: it can enable at once
    host.command()
    host.step()
    assert fw.state == S.ENABLED


def test_heartbeat_timeout_within_3_cycles_of_deadline():
    fw, host = enabled()
    host.run(30)
    last_hb = max(c for c in range(fw.cycle) if c % 10 == 0)
    deadline = last_hb + round(0.15 / DT)
    while fw.state == S.ENABLED:
        host.command()
        host.step()
    tripped = fw.cycle - 1
    assert deadline <= tripped <= deadline + 3
    assert fw.faults_word == F.HEARTBEAT_TIMEOUT and fw.output == [0.0] * 6


def test_torque_applied_only_when_enabled():
    fw, host = make()
    host.step(BOOT_CYCLES + 1)
    host.run(20, mode=M.DISABLE, efforts=(3.0,) * 6)
    assert fw.state == S.IDLE and fw.output == [0.0] * 6 and fw.plant.q == [0.0] * 6
    host.heartbeat(M.FAULT_RESET)
    host.step()
    host.heartbeat(M.ENABLE)
    host.command((3.0,) * 6)  # same period as ENABLE: discarded
    host.step()
    assert fw.state == S.ENABLED and fw.output == [0.0] * 6
    host.command((3.0,) * 6)
    host.step()
    assert fw.output == [3.0] * 6


# ---------------------------------------------------------------- rejections


def _raw_heartbeat(counter, mode_raw, version=p.PROTOCOL_VERSION):
    body = bytes(((mode_raw << 4) | counter, version))
    return p.ID_HEARTBEAT, bytes((p.frame_crc(p.ID_HEARTBEAT, body),)) + body


def test_rejections_are_counted_and_never_applied():
    fw, host = enabled()
    host.run(3, efforts=(1.0,) * 6)
    assert fw.output == [1.0] * 6
    c = host.counters[0x100]
    good_id, good = p.encode(p.Command(0, p.next_counter(c), (5.0, 5.0, 5.0)))
    bad_crc = bytes((good[0] ^ 0x01,)) + good[1:]
    cases = [
        ("crc", good_id, bad_crc),
        ("counter", *p.encode(p.Command(0, c, (5.0, 5.0, 5.0)))),  # repeated
        ("counter", *p.encode(p.Command(0, (c + 8) & 0xF, (5.0, 5.0, 5.0)))),  # stale / jump
        ("length", good_id, good[:7]),
        ("length", good_id, good + b"\x00"),
        ("unknown_id", 0x102, good),
        ("unknown_id", p.ID_FEEDBACK[0], good[:6]),
        ("range", *p.encode(p.Command(0, p.next_counter(c), (12.5, 0.0, 0.0)))),  # > limit
        ("range", *_raw_heartbeat(p.next_counter(host.counters[p.ID_HEARTBEAT]), 7)),  # mode 7
    ]
    reserved = bytearray(good)
    reserved[1] |= 0x10
    reserved[0] = p.frame_crc(good_id, bytes(reserved[1:]))
    cases.append(("range", good_id, bytes(reserved)))
    for reason, i, data in cases:
        assert fw.receive(i, data) == reason, (reason, hex(i), data.hex())
    assert fw.receive(0x100, good, is_extended_id=True) == "unknown_id"
    host.command((1.0,) * 6)
    host.step()
    assert fw.output == [1.0] * 6 and fw.state == S.ENABLED  # nothing rejected was applied
    expected = {"crc": 1, "counter": 2, "length": 2, "unknown_id": 3, "range": 3, "version": 0}
    assert fw.rejections == expected
    assert fw.rejected == sum(expected.values())
    host.run(20, efforts=(1.0,) * 6)
    status = [m for m in host.decoded(20) if isinstance(m, p.Status)]
    assert status[-1].rejected == fw.rejected
    # A protocol-version mismatch is rejected and a fault of its own.
    assert host.heartbeat(M.ENABLE, version=1) == "version"  # a protocol v1 host
    host.command((1.0,) * 6)
    host.step()
    assert fw.faults_word & F.VERSION_MISMATCH and fw.state == S.FAULT
    assert fw.output == [0.0] * 6 and fw.rejections["version"] == 1


def test_counter_gap_rules():
    fw, host = enabled()
    c = host.counters[0x101]
    for gap, ok in ((1, True), (3, True), (0, False), (4, False), (15, False)):
        i, d = p.encode(p.Command(1, (c + gap) & 0xF, (0.0, 0.0, 0.0)))
        assert (fw.receive(i, d) is None) == ok, gap
        if ok:
            c = (c + gap) & 0xF


def test_error_burst_raises_crc_errors_only_above_the_limit():
    fw, host = enabled()
    i, good = p.encode(p.Command(0, 0, (0.0, 0.0, 0.0)))
    bad = bytes((good[0] ^ 0xFF,)) + good[1:]
    for _ in range(10):  # exactly the limit: no fault
        fw.receive(i, bad)
    host.run(2)
    assert fw.state == S.ENABLED
    fw.receive(i, bad)  # the 11th within the window
    host.run(1)
    assert fw.state == S.FAULT and fw.faults_word & F.CRC_ERRORS
    host.heartbeat(M.FAULT_RESET)
    host.step()
    assert fw.state == S.FAULT  # still 11 in the window
    host.run(int(1.0 / DT), mode=M.DISABLE)
    host.heartbeat(M.FAULT_RESET)
    host.step()
    assert fw.state == S.IDLE


def test_rejected_status_byte_wraps():
    fw, host = enabled()
    for _ in range(300):
        fw.receive(0x7FF, b"")
    host.step(20)
    status = [m for m in host.decoded(20) if isinstance(m, p.Status)][-1]
    assert fw.rejected == 300 and status.rejected == 300 % 256


def test_counter_forgotten_after_a_silent_stream():
    fw, host = enabled()
    host.run(5)
    host.heartbeat(M.DISABLE)
    host.step(30)  # commands silent for > command_timeout
    c = (host.counters[0x100] + 8) & 0xF  # a restarted host: any counter
    assert fw.receive(*p.encode(p.Command(0, c, (0.0, 0.0, 0.0)))) is None


def test_random_frames_never_apply_torque():
    """100,000 random frames: no crash, every one rejected, or accepted but harmless."""
    fw, host = make()
    host.step(BOOT_CYCLES + 1)
    rng = random.Random(20240611)
    ids = sorted(p.HOST_IDS)
    lengths = {p.ID_HEARTBEAT: 3, 0x100: 8, 0x101: 8}
    outcomes: dict[str | None, int] = {}
    accepted_ids: dict[int, int] = {}
    for n in range(100_000):
        if rng.random() < 0.6:
            i = rng.choice(ids)
            length = lengths[i] if rng.random() < 0.8 else rng.randrange(9)
        else:
            i, length = rng.randrange(0x800), rng.randrange(9)
        data = bytes(rng.getrandbits(8) for _ in range(length))
        result = fw.receive(i, data, is_extended_id=rng.random() < 0.02)
        outcomes[result] = outcomes.get(result, 0) + 1
        if result is None:
            accepted_ids[i] = accepted_ids.get(i, 0) + 1
        if n % 20 == 0:
            fw.step()
            assert fw.output == [0.0] * 6 and fw.plant.current == [0.0] * 6
    fw.step()
    accepted = outcomes.get(None, 0)
    print(f"random frames: {outcomes}; accepted by id: {accepted_ids}; state {fw.state.name}")
    assert fw.rejected + accepted == 100_000
    assert fw.state != S.ENABLED and fw.plant.q == [0.0] * 6 and fw.plant.v == [0.0] * 6
    assert accepted < 0.004 * 100_000  # ~1/256 of the CRC checks pass, then counter/range


# ---------------------------------------------------------------- frames and flags


def test_frame_rates_counters_and_flags():
    fw, host = enabled()
    host.sent.clear()
    host.run(200, efforts=(0.5, -0.5, 0.2, 0.0, 0.0, 0.0))
    msgs = host.decoded()
    by_id: dict[type, list] = {}
    for m in msgs:
        by_id.setdefault((type(m), getattr(m, "axis", None)), []).append(m)
    for k in range(6):
        fbs = by_id[(p.Feedback, k)]
        assert len(fbs) == 200
        assert all(p.next_counter(a.counter) == b.counter for a, b in itertools.pairwise(fbs))
    assert len(by_id[(p.Status, None)]) == 10 and len(by_id[(p.Effort, None)]) == 10
    effort = by_id[(p.Effort, None)][-1]
    assert effort.efforts == pytest.approx((0.5, -0.5, 0.2, 0.0, 0.0, 0.0), abs=0.026)
    # 11 N·m: accepted (limit 12), saturated by the 10 A current limit
    host.run(20, efforts=(11.0, -11.0, 1.0, 0.0, 0.0, 0.0))
    last = {m.axis: m for m in host.decoded(1) if isinstance(m, p.Feedback)}
    assert last[0].flags == A.ENABLED | A.SATURATED and last[2].flags == A.ENABLED
    effort = [m for m in host.decoded(20) if isinstance(m, p.Effort)][-1]
    assert effort.efforts[:3] == pytest.approx((10.0, -10.0, 1.0), abs=0.026)
    # position on the wire is the encoder count
    assert last[0].position_counts == p.wrap_position(fw.counts[0])
    # status and effort interleave (effort half a period after status)
    per_cycle = [
        sum(isinstance(p.decode(i, d), (p.Status, p.Effort)) for i, d in c) for c in host.sent
    ]
    assert max(per_cycle) == 1


def test_bus_error_counters_reported():
    fw, host = enabled()
    fw.set_bus_state(5, 7)
    host.run(20)
    st = [m for m in host.decoded(20) if isinstance(m, p.Status)][-1]
    assert (st.tec, st.rec) == (5, 7) and fw.state == S.ENABLED
    fw.set_bus_state(200, 7)
    host.run(1)
    assert fw.state == S.FAULT and fw.faults_word & F.BUS_ERROR


# ---------------------------------------------------------------- fault injection


def test_reboot_is_visible():
    fw, host = enabled()
    host.run(40)
    fw.reboot()
    assert fw.state == S.BOOT and fw.boot_count == 2 and fw.faults_word == F.REBOOTED
    assert fw.rejected == 0 and fw.output == [0.0] * 6
    host.step(BOOT_CYCLES + 20)
    st = [m for m in host.decoded(BOOT_CYCLES + 20) if isinstance(m, p.Status)]
    assert st[0].counter == 0 and st[0].state == S.BOOT and st[-1].state == S.IDLE
    assert st[-1].boot_count == 2 and st[-1].faults == F.REBOOTED


def test_reboot_at_from_the_knobs():
    fw, host = make(faults=FaultInjection(reboot_at=0.3))
    host.step(210)
    assert fw.boot_count == 2 and fw.faults.reboot_at is None
    assert fw.state == S.IDLE  # booted again after 0.1 s


def test_rx_drop_and_tx_faults():
    fw, host = make(faults=FaultInjection(rx_drop=1.0))
    host.step(BOOT_CYCLES + 1)
    assert host.heartbeat(M.FAULT_RESET) == "dropped"
    fw, host = make(faults=FaultInjection(tx_drop=0.5, seed=3))
    host.step(1000)
    sent = sum(len(c) for c in host.sent)
    total = 1000 * 6 + 2 * 1000 // 20  # feedback every cycle, status and effort every 20
    assert 0.45 * total < sent < 0.55 * total and fw.tx_dropped == total - sent
    fw, host = make(faults=FaultInjection(tx_delay_cycles=3))
    host.step(3)
    assert host.sent == [[], [], []]
    host.step()
    assert [i for i, _ in host.sent[3]][:6] == list(p.ID_FEEDBACK)
    fw, host = make(faults=FaultInjection(silent=True))
    host.step(100)
    assert all(c == [] for c in host.sent) and fw.frames_sent == 0


def test_tx_bit_flip_flips_one_bit():
    ref, ref_host = make()
    fw, host = make(faults=FaultInjection(tx_bit_flip=1.0))
    ref_host.step(5)
    host.step(5)
    for a, b in zip(ref_host.sent, host.sent, strict=True):
        for (ia, da), (ib, db) in zip(a, b, strict=True):
            assert ia == ib
            diff = int.from_bytes(da, "little") ^ int.from_bytes(db, "little")
            assert bin(diff).count("1") == 1


def test_stuck_axis_freezes_and_stall_is_detected():
    fw, host = enabled()
    fw.faults.stuck_axis = 4
    q4 = fw.plant.q[4]
    host.run(int(0.3 / DT) + 5, efforts=(9.0,) * 6)
    assert fw.plant.q[4] == q4
    assert fw.state == S.FAULT and fw.faults_word & F.AXIS_STUCK
    fb = [m for m in host.decoded(1) if isinstance(m, p.Feedback)]
    assert fb[4].flags & A.FAULT


def test_small_encoder_noise_is_noise_not_a_fault():
    fw, host = enabled()
    fw.faults.encoder_noise_axis, fw.faults.encoder_noise_counts = 1, 20
    host.run(100)
    assert fw.state == S.ENABLED
    positions = {
        m.position_counts for m in host.decoded(100) if isinstance(m, p.Feedback) and m.axis == 1
    }
    near = {p.wrap_position(c + (1 << 19)) - (1 << 19) for c in positions}  # about 0, signed
    assert len(near) > 10 and max(near) - min(near) <= 40


def test_config_validation():
    with pytest.raises(FirmwareConfigError, match="unknown keys"):
        FirmwareConfig.from_mapping({"heartbeat_timeout_s": 1})
    with pytest.raises(FirmwareConfigError, match="rx_drop"):
        FaultInjection(rx_drop=1.5)
    with pytest.raises(FirmwareConfigError, match="stuck_axis"):
        FaultInjection(stuck_axis=6)
    with pytest.raises(FirmwareConfigError, match="command_timeout"):
        FirmwareConfig(command_timeout=0.0)
    assert FirmwareConfig.from_mapping(None) == FirmwareConfig()
    assert math.isclose(FirmwareConfig().command_timeout / DT, 10)
