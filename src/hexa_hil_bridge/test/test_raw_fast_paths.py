"""The host cycle's fast paths give what the general paths give.

hexa_ipc's raw API (``recv_raw``, ``send_raw``, ``raw_message``) against python-can's
``recv``/``send``; BridgeRunner on that API against its python-can path (and the fallback on
other buses); BridgeCore's feedback fast path against the decode path; the command and
heartbeat encoders against :func:`protocol.encode`.
"""

from __future__ import annotations

import os
import random
import time
from collections.abc import Callable
from pathlib import Path
from unittest import mock

import can
import pytest

from hexa_hil_bridge import protocol as p
from hexa_hil_bridge.bridge_core import BridgeConfig, BridgeCore, DriveState
from hexa_hil_bridge.bridge_runner import BridgeRunner, has_raw_api
from hexa_hil_bridge.ipc_bus import IpcBus
from hexa_hil_bridge.target_sim import TargetConfig, TargetSim


@pytest.fixture(autouse=True)
def _runtime_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))  # the channel directories live here


def _fields(m: can.Message) -> tuple[object, ...]:
    return (
        m.arbitration_id,
        bytes(m.data),
        m.dlc,
        m.is_extended_id,
        m.is_remote_frame,
        m.is_error_frame,
        m.is_fd,
        m.bitrate_switch,
        m.error_state_indicator,
        m.is_rx,
        m.channel,
    )


def _pair(channel: str) -> tuple[IpcBus, IpcBus]:
    a, b = IpcBus(channel), IpcBus(channel)
    time.sleep(0.25)  # the peer lists refresh every 0.2 s
    return a, b


def test_send_raw_and_recv_raw_round_trip_like_send_and_recv() -> None:
    a, b = _pair("raw1")
    try:
        before = time.time()
        a.send_raw(0x200, b"\x01\x02\x03\x04\x05\x06")
        a.send(can.Message(arbitration_id=0x200, data=b"\x01\x02\x03\x04\x05\x06",
                           is_extended_id=False))  # fmt: skip
        a.send(can.Message(arbitration_id=0x1ABCDE, data=b"\x09" * 8, is_extended_id=True))
        a.send(can.Message(arbitration_id=0x40, data=b"\x00\x20", is_error_frame=True))
        time.sleep(0.05)
        raw = b.recv_raw()
        assert [r[1:4] for r in raw] == [
            (0x200, b"\x01\x02\x03\x04\x05\x06", False),
            (0x200, b"\x01\x02\x03\x04\x05\x06", False),
            (0x1ABCDE, b"\x09" * 8, False),
            (0x40, b"\x00\x20", True),
        ]
        assert all(before <= r[0] <= time.time() for r in raw)
        assert [r[0] for r in raw] == sorted(r[0] for r in raw)
        msgs = [b.raw_message(r) for r in raw]
        assert _fields(msgs[0]) == _fields(msgs[1])  # send_raw = send of a standard frame
        assert msgs[2].is_extended_id and msgs[3].is_error_frame
        # the same frames through recv: equal messages
        for m in msgs:
            a.send(m)
        time.sleep(0.05)
        again = [b.recv(0.5) for _ in msgs]
        assert all(m is not None for m in again)
        assert [_fields(m) for m in again] == [_fields(m) for m in msgs]  # type: ignore[arg-type]
        assert b.recv_raw() == [] and b.recv(0.0) is None
    finally:
        a.shutdown()
        b.shutdown()


def test_recv_raw_takes_at_most_limit_and_leaves_the_rest_queued_in_order() -> None:
    a, b = _pair("raw2")
    try:
        for i in range(40):
            a.send_raw(0x101, bytes([i]))
        time.sleep(0.05)
        first = b.recv_raw(25)
        m = b.recv(0.0)  # the python-can API reads the same queue
        rest = b.recv_raw(25)
    finally:
        a.shutdown()
        b.shutdown()
    assert m is not None
    got = [r[2][0] for r in first] + [m.data[0]] + [r[2][0] for r in rest]
    assert len(first) == 25 and got == list(range(40))


def test_recv_raw_applies_the_bus_filters_as_recv_does() -> None:
    a, b = _pair("raw3")
    b.set_filters([{"can_id": 0x200, "can_mask": 0x7F0, "extended": False}])
    try:
        for arb in (0x100, 0x201, 0x205, 0x280):
            a.send_raw(arb, b"\x00")
        time.sleep(0.05)
        assert [r[1] for r in b.recv_raw()] == [0x201, 0x205]
    finally:
        a.shutdown()
        b.shutdown()


def test_the_raw_api_is_found_on_ipc_buses_only() -> None:
    virtual = can.Bus(interface="virtual", channel=f"raw_detect_{os.getpid()}")
    ipc = IpcBus("raw4")
    try:
        assert has_raw_api(ipc)
        assert not has_raw_api(virtual)
        assert not has_raw_api(mock.Mock())  # a mock's invented attributes do not count
        assert BridgeRunner(ipc, BridgeCore()).raw_io
        assert not BridgeRunner(virtual, BridgeCore()).raw_io
    finally:
        virtual.shutdown()
        ipc.shutdown()


def _run_cycles(raw_io: bool, channel: str, cycles: Callable[..., None]) -> tuple[object, ...]:
    """A target_sim and an outside-cycle runner on hexa_ipc, 40 cycles with commands."""
    host, target_bus = _pair(channel)
    sim = TargetSim(target_bus, TargetConfig())
    core = BridgeCore(BridgeConfig())
    states: list[tuple[DriveState, float]] = []
    frames: list[tuple[object, ...]] = []
    runner = BridgeRunner(
        host,
        core,
        on_state=lambda s, t: states.append((s, t)),
        on_frame=lambda m, rx: frames.append((rx, *_fields(m))),
        late_state_cycles=0.0,
    )
    runner.raw_io = raw_io
    cycles(runner, core, sim, host, target_bus)
    stats = dict(vars(core.stats))
    return (
        stats["rx_frames"],
        stats["rx_feedback"],
        stats["tx_frames"],
        stats["rx_malformed"],
        stats["states_published"],
        len(states),
        [s.positions for s, _ in states[:5]],
        [f for f in frames if f[0]][:20],  # rx frames: every field but the timestamp
        [f for f in frames if not f[0]][:6],
        runner.tx_errors,
        runner.handler_errors,
    )


def test_the_runner_on_the_raw_api_does_what_the_python_can_path_does(
    forty_cycles: Callable[..., None],
) -> None:
    raw = _run_cycles(True, "raw5", forty_cycles)
    plain = _run_cycles(False, "raw5", forty_cycles)  # the same channel: equal messages
    assert raw[1] > 100 and raw[4] > 10 and raw[3] == 0  # feedback flowed, sets were complete
    assert raw[9] == raw[10] == 0
    assert raw[7] == plain[7] and raw[8] == plain[8]  # on_frame got equal messages
    assert raw[0] == pytest.approx(plain[0], abs=16) and raw[2] == plain[2]


def test_the_raw_read_keeps_the_backlog_bounds() -> None:
    """As test_a_backlog_is_dropped_and_counted_not_drained_in_one_cycle, on hexa_ipc."""
    host, target_bus = _pair("raw7")
    sim = TargetSim(target_bus, TargetConfig())
    core = BridgeCore(BridgeConfig())
    seen: list[int] = []
    runner = BridgeRunner(
        host, core, on_frame=lambda m, rx: seen.append(m.arbitration_id) if rx else None
    )
    assert runner.raw_io
    runner.start(threads=False)
    try:
        assert runner.read() == 0  # the first read discards what queued up before it
        for _ in range(150):
            sim.step()
        time.sleep(0.05)
        reads = []
        while (n := runner.read()) != 0:
            reads.append(n)
    finally:
        runner.stop()
        host.shutdown()
        target_bus.shutdown()
    assert len(seen) >= 150 * 6
    assert all(n <= 32 for n in reads), reads
    assert runner.rx_backlog_events >= 3 and runner.rx_backlog_max == 256
    assert runner.rx_backlog_dropped == len(seen) - core.stats.rx_frames
    assert core.stats.rx_malformed == 0 and core.stats.states_published >= 3


def _frames(rng: random.Random, n: int) -> list[tuple[int, bytes]]:
    """Feedback sets with repeats, skips, jumps and bad lengths; some status/effort/host ids."""
    out: list[tuple[int, bytes]] = []
    counts = [rng.randrange(-(1 << 22), 1 << 22) for _ in range(6)]
    vels = [rng.randrange(-1000, 1000) / 128.0 for _ in range(6)]
    counter = 0
    for _ in range(n):
        counter = (counter + rng.choice([1, 1, 1, 0, 2, 7])) & 0xF
        for a in range(6):
            vels[a] += rng.choice([0.0, 0.0, rng.randrange(-200, 200) / 128.0, 5.0])
            vels[a] = max(-15.0, min(15.0, vels[a]))
            moved = p.rad_to_counts(vels[a] * 0.002)  # as the velocity says, or not
            counts[a] += rng.choice([moved, moved, rng.randrange(-3000, 3000), 0, 1 << 22])
            flags = p.AxisFlag(rng.randrange(16))
            vel = vels[a]
            out.append(p.encode(p.Feedback(a, counter, flags, p.wrap_position(counts[a]), vel)))
            r = rng.random()
            if r < 0.03:
                arb, data = out.pop()
                out.append((arb, data[: rng.randrange(9)]))  # wrong length
            elif r < 0.05:  # (random bytes: nearly always a CRC error)
                out.append((0x200 + rng.randrange(6), bytes(rng.randrange(256) for _ in range(6))))
        if rng.random() < 0.2:
            out.append(p.encode(p.Status(counter, p.State.ENABLED, p.Fault(0), 0, 0, 0, 1)))
            out.append(p.encode(p.Effort(counter, tuple([0.5] * 6))))
        if rng.random() < 0.05:
            out.append(p.encode(p.Heartbeat(counter, p.Mode.ENABLE)))
    return out


@pytest.mark.parametrize("seed", range(4))
def test_the_feedback_fast_path_of_on_frame_equals_the_decode_path(seed: int) -> None:
    """A memoryview takes the general path (p.decode); bytes and bytearray the fast one."""
    rng = random.Random(seed)
    frames = _frames(rng, 300)
    # odd seeds without the consistency check, so that more frames reach the later steps
    config = BridgeConfig() if seed % 2 == 0 else BridgeConfig(max_drive_acceleration=0.0)
    fast, fast2, general = BridgeCore(config), BridgeCore(config), BridgeCore(config)
    for core in (fast, fast2, general):
        core.activate()
    t = 100.0
    for i, (arb, data) in enumerate(frames):
        t += rng.choice([0.0, 0.0003, 0.002])
        a = fast.on_frame(arb, data, t)
        b = fast2.on_frame(arb, bytearray(data), t)
        c = general.on_frame(arb, memoryview(data), t)
        assert a == b == c, i
    assert vars(fast.stats) == vars(fast2.stats) == vars(general.stats)
    assert fast.faults == general.faults and fast.fault_reasons == general.fault_reasons
    assert fast.stats.rx_feedback + fast.stats.rx_implausible > 300 and fast.stats.rx_malformed > 0
    assert fast.stats.rx_counter_errors > 0 and fast.stats.states_published > 10


@pytest.mark.parametrize("seed", range(3))
def test_the_command_and_heartbeat_encoders_equal_encode(seed: int) -> None:
    rng = random.Random(seed)
    for _ in range(500):
        group, counter = rng.choice([0, 1]), rng.randrange(16)
        efforts = tuple(rng.uniform(-32.7685, 32.7675) for _ in range(3))
        assert p.encode_command(group, counter, efforts) == p.encode(
            p.Command(group, counter, efforts)  # type: ignore[arg-type]
        )
        mode = rng.choice(list(p.Mode))
        assert p.encode_heartbeat(counter, mode) == p.encode(p.Heartbeat(counter, mode))
    for bad in ((2, 0, (0.0,) * 3), (0, 16, (0.0,) * 3), (0, 0, (40.0, 0.0, 0.0)),
                (0, 0, (float("nan"), 0.0, 0.0)), (0, 0, (0.0, 0.0))):  # fmt: skip
        with pytest.raises(p.RangeError):
            p.encode_command(*bad)  # type: ignore[arg-type]
    with pytest.raises(p.RangeError):
        p.encode_heartbeat(16, p.Mode.ENABLE)
