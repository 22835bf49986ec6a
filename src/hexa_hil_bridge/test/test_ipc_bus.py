"""hexa_ipc: a python-can bus between processes on Unix seqpacket sockets (no root, no vcan)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import can
import pytest

from hexa_hil_bridge.ipc_bus import INTERFACE, IpcBus, channel_dir, register


@pytest.fixture(autouse=True)
def _runtime_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))  # the channel directories live here


def _msg(i: int, **kw: object) -> can.Message:
    return can.Message(
        arbitration_id=0x100 + i, data=bytes([i, 1, 2, 3]), is_extended_id=False, **kw
    )


def test_every_other_bus_on_the_channel_gets_every_frame_with_its_fields() -> None:
    register()
    a = can.Bus(interface=INTERFACE, channel="t1")
    b = can.Bus(interface=INTERFACE, channel="t1")
    c = can.Bus(interface=INTERFACE, channel="t1")
    other = can.Bus(interface=INTERFACE, channel="t2")
    try:
        time.sleep(0.25)  # the peer lists refresh every 0.2 s
        before = time.time()
        a.send(_msg(1))
        ext = can.Message(arbitration_id=0x1ABCDE, data=b"\x09" * 8, is_extended_id=True)
        a.send(ext)
        for bus in (b, c):
            m1, m2 = bus.recv(1.0), bus.recv(1.0)
            assert m1 is not None and m2 is not None
            assert (m1.arbitration_id, bytes(m1.data), m1.is_extended_id) == (
                0x101,
                b"\x01\x01\x02\x03",
                False,
            )
            assert (m2.arbitration_id, bytes(m2.data), m2.is_extended_id) == (
                0x1ABCDE,
                b"\x09" * 8,
                True,
            )
            assert m1.is_rx and before <= m1.timestamp <= time.time()
        assert a.recv(0.05) is None  # not its own frames
        assert other.recv(0.05) is None  # another channel hears nothing
        assert b.recv(0.0) is None  # timeout 0: non-blocking
    finally:
        for bus in (a, b, c, other):
            bus.shutdown()
    assert not list(channel_dir("t1").glob("*.sock"))  # shutdown removes the socket files


def test_a_peer_that_went_away_is_dropped_and_bad_channels_are_refused() -> None:
    a, b = IpcBus("t3"), IpcBus("t3")
    time.sleep(0.25)
    b.shutdown()
    a.send(_msg(2))  # b's socket is gone: no error, and it leaves the list
    assert a.peers == []
    a.shutdown()
    for bad in ("", "a/b", ".."):
        with pytest.raises(ValueError, match="plain name"):
            IpcBus(bad)


def test_a_receiver_that_reads_late_still_gets_hundreds_of_frames_in_order() -> None:
    """Not capped at net.unix.max_dgram_qlen (10 by default) as a datagram socket would be: 300
    frames from two senders wait while the receiver is busy, then come out in send order."""
    rx, a, b = IpcBus("t5"), IpcBus("t5"), IpcBus("t5")
    try:
        time.sleep(0.25)
        for i in range(150):
            a.send(can.Message(arbitration_id=0x101, data=[i % 256], is_extended_id=False))
            b.send(can.Message(arbitration_id=0x102, data=[i % 256], is_extended_id=False))
        got = []
        while (m := rx.recv(0.0 if not got else 0.2)) is not None:  # 0: what is there now
            got.append((m.arbitration_id, m.data[0], m.timestamp))
    finally:
        for bus in (rx, a, b):
            bus.shutdown()
    assert a.dropped == b.dropped == 0
    assert len(got) == 300
    assert [t for *_, t in got] == sorted(t for *_, t in got)
    assert [d for i, d, _ in got if i == 0x101] == [i % 256 for i in range(150)]


def test_across_processes_round_trip(tmp_path: Path) -> None:
    echo = textwrap.dedent(
        """
        import sys, time, can
        from hexa_hil_bridge.ipc_bus import INTERFACE, register
        register()
        b = can.Bus(interface=INTERFACE, channel="t4")
        print("ready", flush=True)
        end = time.time() + 20
        n = 0
        while time.time() < end and n < 500:
            m = b.recv(0.1)
            if m is not None:
                b.send(can.Message(arbitration_id=m.arbitration_id + 1, data=m.data,
                                   is_extended_id=False))
                n += 1
        b.shutdown()
        """
    )
    env = dict(os.environ, XDG_RUNTIME_DIR=str(tmp_path))
    p = subprocess.Popen([sys.executable, "-c", echo], stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert p.stdout is not None and p.stdout.readline().strip() == "ready"
        register()
        a = can.Bus(interface=INTERFACE, channel="t4")
        time.sleep(0.3)
        for i in range(500):
            a.send(
                can.Message(arbitration_id=0x200, data=bytes([i % 256] * 8), is_extended_id=False)
            )
            m = a.recv(2.0)
            assert m is not None and m.arbitration_id == 0x201 and m.data[0] == i % 256, i
        a.shutdown()
    finally:
        p.wait(timeout=20)
    assert p.returncode == 0


def test_the_interfaces_come_from_the_entry_points(tmp_path: Path) -> None:
    """A program that never imports hexa_hil_bridge opens both buses by name (python-can reads
    the package's can.interface entry points), and the fallback does not replace them."""
    code = textwrap.dedent(
        """
        import sys, can
        assert "hexa_hil_bridge" not in sys.modules
        print(can.interfaces.BACKENDS["hexa_ipc"], can.interfaces.BACKENDS["hexa_virtual"])
        with can.Bus(interface="hexa_ipc", channel="ep") as a, can.Bus(interface="hexa_virtual",
                                                                        channel="ep") as b:
            print(type(a).__name__, type(b).__name__)
        """
    )
    env = dict(os.environ, XDG_RUNTIME_DIR=str(tmp_path))
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env
    )
    assert out.returncode == 0, out.stderr
    assert "('hexa_hil_bridge.ipc_bus', 'IpcBus')" in out.stdout
    assert "IpcBus FastVirtualBus" in out.stdout
    before = dict(can.interfaces.BACKENDS)
    register()
    assert can.interfaces.BACKENDS == before
