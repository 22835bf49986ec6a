"""FastVirtualBus: the same frames as python-can's virtual bus, without the deepcopy."""

from __future__ import annotations

import itertools
import os
import time

import can
import pytest

from hexa_hil_bridge.fast_virtual import INTERFACE, FastVirtualBus, register

_n = itertools.count()


@pytest.fixture
def channel() -> str:
    return f"fast_virtual_{os.getpid()}_{next(_n)}"


def test_registered_name_opens_the_fast_bus(channel: str) -> None:
    register()
    bus = can.Bus(interface=INTERFACE, channel=channel)
    try:
        assert isinstance(bus, FastVirtualBus)
    finally:
        bus.shutdown()


def test_frames_match_those_of_the_plain_virtual_bus(channel: str) -> None:
    register()
    fast = can.Bus(interface=INTERFACE, channel=channel)
    plain_rx = can.Bus(interface="virtual", channel=channel)
    fast_rx = can.Bus(interface=INTERFACE, channel=channel)
    plain_tx = can.Bus(interface="virtual", channel=channel)
    try:
        data = bytearray(b"\x01\x02\x03\x04\x05\x06")
        msg = can.Message(arbitration_id=0x201, data=data, is_extended_id=False)
        fast.send(msg)
        data[0] = 0xFF  # the sender's buffer changes afterwards: the copies must not
        a = plain_rx.recv(1.0)
        b = fast_rx.recv(1.0)
        assert fast.recv(0.0) is None  # not its own frames
        assert a is not None and b is not None
        assert a is not b and a.data is not b.data
        for m in (a, b):
            assert (m.arbitration_id, bytes(m.data), m.dlc, m.is_rx) == (
                0x201,
                bytes(range(1, 7)),
                6,
                True,
            )
            assert m.channel == channel and abs(m.timestamp - time.time()) < 5.0
        # And the other way: a plain virtual sender reaches the fast bus.
        plain_tx.send(can.Message(arbitration_id=0x80, data=b"\x07", is_extended_id=False))
        c = fast.recv(1.0)
        assert c is not None and c.arbitration_id == 0x80 and bytes(c.data) == b"\x07"
    finally:
        for bus in (fast, plain_rx, fast_rx, plain_tx):
            bus.shutdown()


def test_error_and_remote_flags_are_kept(channel: str) -> None:
    register()
    tx = can.Bus(interface=INTERFACE, channel=channel)
    rx = can.Bus(interface=INTERFACE, channel=channel)
    try:
        tx.send(can.Message(arbitration_id=0x40, is_error_frame=True, data=b"\x00" * 8))
        tx.send(
            can.Message(arbitration_id=0x123, is_remote_frame=True, dlc=4, is_extended_id=False)
        )
        e, r = rx.recv(1.0), rx.recv(1.0)
        assert e is not None and e.is_error_frame and e.arbitration_id == 0x40
        assert r is not None and r.is_remote_frame and r.dlc == 4
    finally:
        tx.shutdown()
        rx.shutdown()
