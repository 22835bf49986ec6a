"""hexa_ipc's batched system calls and BridgeRunner's one-lock read give what the plain paths give.

``recvmmsg`` (one call for every packet waiting) against one ``recv`` per packet (the fallback,
``bus._mm = None``); ``send_raw_many`` against ``send_raw`` per frame; the runner's read without
an ``on_frame`` callback (all frames decoded under one take of the lock) against its frame-by-frame
read with one.
"""

from __future__ import annotations

import math
import random
import socket
import struct
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import can
import pytest

from hexa_hil_bridge import ipc_bus
from hexa_hil_bridge.bridge_core import BridgeConfig, BridgeCore, DriveState
from hexa_hil_bridge.bridge_runner import BridgeRunner
from hexa_hil_bridge.ipc_bus import IpcBus
from hexa_hil_bridge.target_sim import TargetConfig, TargetSim

needs_mmsg = pytest.mark.skipif(ipc_bus._MMSG is None, reason="no recvmmsg here")


@pytest.fixture(autouse=True)
def _runtime_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))  # the channel directories live here


def _buses(channel: str, n: int) -> list[IpcBus]:
    buses = [IpcBus(channel) for _ in range(n)]
    time.sleep(0.25)  # the peer lists refresh every 0.2 s
    return buses


def _mixed_messages() -> list[can.Message]:
    return [
        can.Message(arbitration_id=0x181, data=b"\x01\x02\x03\x04\x05\x06", is_extended_id=False),
        can.Message(arbitration_id=0x1ABCDE, data=b"\x09" * 8, is_extended_id=True),
        can.Message(arbitration_id=0x40, data=b"\x00\x20", is_error_frame=True),
        can.Message(arbitration_id=0x7FF, is_remote_frame=True, dlc=3, is_extended_id=False),
        can.Message(
            arbitration_id=0x123, data=bytes(range(64)), is_fd=True, bitrate_switch=True,
            error_state_indicator=True, is_extended_id=False,
        ),
        can.Message(arbitration_id=0x100, data=b"", is_extended_id=False),
    ]  # fmt: skip


@needs_mmsg
def test_recvmmsg_gives_the_frames_one_recv_per_packet_gives() -> None:
    sender, batched, plain = _buses("mm1", 3)
    plain._mm = None  # the fallback: recv until EAGAIN
    assert batched._mm is not None
    try:
        for m in _mixed_messages():
            sender.send(m)
        sender.send_raw(0x200, b"\x05\x06\x07")
        time.sleep(0.05)
        got, ref = batched.recv_raw(), plain.recv_raw()
        assert len(got) == 7 and got == ref  # every field, the sender's timestamps included
        assert [batched.raw_message(r).is_fd for r in got][4] is True
        assert batched.recv_raw() == plain.recv_raw() == []
    finally:
        for bus in (sender, batched, plain):
            bus.shutdown()


@needs_mmsg
def test_more_packets_than_one_recvmmsg_takes_all_arrive_in_order() -> None:
    sender, receiver = _buses("mm2", 2)
    try:
        count = 3 * ipc_bus._MMSG_VLEN + 5
        for i in range(count):
            sender.send_raw(0x100 + (i % 0x600), i.to_bytes(2, "little"))
        time.sleep(0.1)
        got = receiver.recv_raw(limit=1000)
        assert [int.from_bytes(r[2], "little") for r in got] == list(range(count))
    finally:
        sender.shutdown()
        receiver.shutdown()


@pytest.mark.parametrize("batched", [True, False])
def test_a_peer_that_closes_is_dropped_after_its_last_frames(batched: bool) -> None:
    sender, receiver = _buses(f"mm3{batched}", 2)
    if not batched:
        receiver._mm = None
    try:
        sender.send_raw(0x181, b"\x01" * 6)
        sender.send_raw(0x182, b"\x02" * 6)
        time.sleep(0.05)
        sender.shutdown()
        time.sleep(0.05)
        got = receiver.recv_raw()
        assert [r[1] for r in got] == [0x181, 0x182]
        assert receiver._inbound == {}  # the closed connection is gone
        assert receiver.recv_raw() == []
    finally:
        receiver.shutdown()


@pytest.mark.parametrize("batched", [True, False])
def test_malformed_packets_are_read_as_recv_reads_them(batched: bool) -> None:
    (receiver,) = _buses(f"mm4{batched}", 1)
    if not batched:
        receiver._mm = None
    conn = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    try:
        conn.connect(str(receiver.path))
        # data shorter than its length field says: the bytes that are there
        conn.send(ipc_bus._HEAD.pack(1.5, 0x181, 0, 8, 8) + b"\x01\x02\x03")
        time.sleep(0.05)
        assert receiver.recv_raw() == [(1.5, 0x181, b"\x01\x02\x03", False, 0, 8)]
        conn.send(b"\x00\x01\x02")  # no header: struct.error, as before
        time.sleep(0.05)
        with pytest.raises(struct.error):
            receiver.recv_raw()
    finally:
        conn.close()
        receiver.shutdown()


def _random_packets(rng: random.Random, count: int) -> list[bytes]:
    """Packets as peers send them, and as they should not: every length 0..64, any flags and
    stamp, data shorter than its length field, packets longer than a receive slot."""
    out = []
    for _ in range(count):
        n = rng.randrange(65)
        data = rng.randbytes(n)
        stamp = rng.choice([rng.uniform(0, 2e9), -1.0, math.inf, math.nan, 0.0])
        head = ipc_bus._HEAD.pack(stamp, rng.randrange(1 << 32), rng.randrange(256),
                                  rng.randrange(256), n)  # fmt: skip
        kind = rng.random()
        if kind < 0.1:
            data = data[: rng.randrange(n + 1)]  # cut short
        elif kind < 0.15:
            data += rng.randbytes(rng.randrange(1, 40))  # beyond the slot: truncated
        out.append(head + data)
    return out


def _read_all(take: Callable[[int, list[Any]], bool], packets: list[bytes], close: bool) -> Any:
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    a.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
    b.setblocking(False)
    try:
        for packet in packets:
            a.send(packet)
        if close:
            a.close()
        batch: list[Any] = []
        try:
            alive = take(b.fileno(), batch)
        except struct.error as exc:
            return repr(batch), "struct.error", str(exc)
        return repr(batch), alive  # repr: NaN stamps compare equal
    finally:
        a.close()
        b.close()


@needs_mmsg
@pytest.mark.skipif(ipc_bus._take_call() is None, reason="the extension is not built")
@pytest.mark.parametrize("seed", range(6))
def test_the_compiled_receive_path_reads_what_the_python_one_reads(seed: int) -> None:
    rng = random.Random(seed)
    fast = ipc_bus._take_call()
    mm = ipc_bus._MmsgBuffers()

    def python(fd: int, batch: list[Any]) -> bool:
        return ipc_bus.IpcBus._take_mmsg(fd, mm, batch)

    for count in (0, 1, 5, ipc_bus._MMSG_VLEN, ipc_bus._MMSG_VLEN + 1, 3 * ipc_bus._MMSG_VLEN + 7):
        packets = _random_packets(rng, count)
        for close in (False, True):
            want = _read_all(python, packets, close)
            assert _read_all(fast, packets, close) == want, (count, close)
    # no header: both raise the same struct.error, after the packets before it
    packets = [*_random_packets(rng, 3), b"\x00\x01\x02", *_random_packets(rng, 2)]
    want = _read_all(python, packets, False)
    assert want[1] == "struct.error"
    assert _read_all(fast, packets, False) == want


def test_pure_python_receive_path_when_asked(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HEXA_BRIDGE_PURE", "1")
    assert ipc_bus._take_call() is None


def test_send_raw_many_sends_what_send_raw_sends_to_every_peer() -> None:
    sender, r1, r2 = _buses("mm5", 3)
    frames = [(0x080, b"\x11\x22\x33"), (0x101, b"\x01" * 8), (0x102, b"\x02" * 8)]
    try:
        before = time.time()
        assert sender.send_raw_many(frames) == []
        for arb, data in frames:
            sender.send_raw(arb, data)
        assert sender.send_raw_many([]) == []
        time.sleep(0.05)
        for receiver in (r1, r2):
            got = receiver.recv_raw()
            assert [(r[1], r[2], r[3], r[4], r[5]) for r in got] == [
                (arb, data, False, 0, len(data)) for arb, data in frames * 2
            ]
            assert before <= got[0][0] <= got[1][0] <= got[2][0] <= time.time()
        r2.shutdown()  # a peer that has gone is dropped, the others still get the frames
        time.sleep(0.05)
        assert sender.send_raw_many(frames) == []
        sender.send_raw_many(frames)
        assert str(r2.path) not in sender.peers
        time.sleep(0.05)
        assert len(r1.recv_raw()) == 6
    finally:
        for bus in (sender, r1, r2):
            bus.shutdown()


def _run(channel: str, with_on_frame: bool, cycles: Callable[..., None]) -> tuple[object, ...]:
    host, target_bus = _buses(channel, 2)
    sim = TargetSim(target_bus, TargetConfig())
    core = BridgeCore(BridgeConfig())
    states: list[tuple[DriveState, float]] = []
    tx: list[tuple[int, bytes]] = []
    runner = BridgeRunner(
        host,
        core,
        on_state=lambda s, t: states.append((s, t)),
        on_frame=(
            (lambda m, rx: None if rx else tx.append((m.arbitration_id, bytes(m.data))))
            if with_on_frame
            else None
        ),
        late_state_cycles=0.0,
    )
    assert runner.raw_io and runner._send_many is not None
    cycles(runner, core, sim, host, target_bus)
    st = core.stats
    return (
        st.rx_feedback,
        st.states_published,
        st.tx_frames,
        st.rx_malformed,
        [s.positions for s, _ in states[:8]],
        len(states),
        runner.tx_errors,
        runner.handler_errors,
        len(tx),
    )


def test_the_one_lock_read_and_batched_write_do_what_the_frame_by_frame_paths_do(
    forty_cycles: Callable[..., None],
) -> None:
    fast = _run("mm6", with_on_frame=False, cycles=forty_cycles)
    each = _run("mm6", with_on_frame=True, cycles=forty_cycles)
    assert fast[0] > 100 and fast[1] > 10 and fast[3] == 0
    assert fast[:8] == each[:8]
    assert each[8] == each[2]  # every frame sent reached on_frame (stop()'s DISABLE too)


def test_the_one_lock_read_counts_a_failing_state_handler_and_goes_on() -> None:
    host, target_bus = _buses("mm7", 2)
    sim = TargetSim(target_bus, TargetConfig())
    core = BridgeCore(BridgeConfig())
    calls: list[float] = []

    def on_state(state: DriveState, stamp: float) -> None:
        calls.append(stamp)
        raise RuntimeError("handler failed")

    runner = BridgeRunner(host, core, on_state=on_state, late_state_cycles=0.0)
    runner.start(threads=False)
    try:
        runner.read()
        for _ in range(4):  # (the first set starts the axes: its frames wait for the next)
            sim.step()
        time.sleep(0.05)
        assert runner.read() >= 24
    finally:
        runner.stop()
        host.shutdown()
        target_bus.shutdown()
    assert len(calls) == 3 and runner.handler_errors == 3
    assert isinstance(runner.last_handler_error, RuntimeError)
