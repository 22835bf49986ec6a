"""A real SocketCAN bus (vcan0) and rclpy, inside User-Mode Linux.

The host kernel has no CAN support, so these tests run inside UML: `make test-uml` (which runs
`tools/uml_vcan_run.sh -- bash -c 'source tools/env.sh && pytest -q test/uml'`). Anywhere without
a vcan0 (a normal `pytest` or `make test` on the host) they are skipped.

Python runs several times slower inside UML; the rates and timeouts here allow for that.
"""

import itertools
import os
import threading
import time
from pathlib import Path

import can
import pytest

VCAN = "vcan0"
VCAN_SYSFS = Path("/sys/class/net") / VCAN

pytestmark = pytest.mark.skipif(
    not VCAN_SYSFS.exists(),
    reason=f"needs a SocketCAN {VCAN} (this kernel has none): run `make test-uml`, which boots "
    "User-Mode Linux with tools/uml_vcan_run.sh",
)

RECV_TIMEOUT_S = 2.0


def _bus(**kwargs) -> can.BusABC:
    return can.Bus(interface="socketcan", channel=VCAN, **kwargs)


@pytest.fixture
def pair():
    """Two sockets on vcan0: frames sent on tx arrive on rx (not back on tx)."""
    with _bus() as tx, _bus() as rx:
        yield tx, rx


def _recv(bus: can.BusABC) -> can.Message:
    msg = bus.recv(timeout=RECV_TIMEOUT_S)
    assert msg is not None, f"no frame within {RECV_TIMEOUT_S} s"
    return msg


def _check_same(got: can.Message, sent: can.Message) -> None:
    assert got.arbitration_id == sent.arbitration_id
    assert got.is_extended_id == sent.is_extended_id
    assert got.is_remote_frame == sent.is_remote_frame
    assert got.is_fd == sent.is_fd
    assert got.dlc == sent.dlc
    assert bytes(got.data) == bytes(sent.data)
    assert not got.is_error_frame
    assert got.channel == VCAN


def test_vcan0_is_up():
    assert (VCAN_SYSFS / "operstate").read_text().strip() in ("up", "unknown")
    assert (VCAN_SYSFS / "type").read_text().strip() == "280"  # ARPHRD_CAN


def test_standard_frames_roundtrip(pair):
    tx, rx = pair
    frames = [
        can.Message(arbitration_id=arb, is_extended_id=False, data=bytes(range(i, i + n)))
        for i, (arb, n) in enumerate(
            [
                (0x000, 0),
                (0x001, 1),
                (0x123, 2),
                (0x3FF, 3),
                (0x400, 4),
                (0x555, 5),
                (0x7F0, 6),
                (0x7FE, 7),
                (0x7FF, 8),
            ]
        )
    ]
    for sent in frames:
        tx.send(sent)
    for sent in frames:
        got = _recv(rx)
        _check_same(got, sent)
        assert got.dlc == len(sent.data)
    # No echo to the sending socket (receive_own_messages is off), nothing else on the bus.
    assert tx.recv(timeout=0.1) is None
    assert rx.recv(timeout=0.1) is None


def test_extended_ids_and_remote_frames(pair):
    tx, rx = pair
    frames = [
        can.Message(arbitration_id=arb, is_extended_id=True, data=b"\x11\x22\x33\x44")
        for arb in (0x0, 0x7FF, 0x800, 0x12345, 0x1ABCDEF0, 0x1FFFFFFF)
    ]
    frames.append(can.Message(arbitration_id=0x18FF50E5, is_extended_id=True, data=bytes(8)))
    frames.append(
        can.Message(arbitration_id=0x321, is_remote_frame=True, dlc=6, is_extended_id=False)
    )
    for sent in frames:
        tx.send(sent)
    for sent in frames:
        _check_same(_recv(rx), sent)
    assert rx.recv(timeout=0.1) is None


def test_receive_filters(pair):
    tx, rx = pair
    rx.set_filters([{"can_id": 0x100, "can_mask": 0x7F0, "extended": False}])
    for arb in (0x0FF, 0x100, 0x10F, 0x110, 0x200):
        tx.send(can.Message(arbitration_id=arb, is_extended_id=False, data=[arb & 0xFF]))
    got = [_recv(rx).arbitration_id for _ in range(2)]
    assert got == [0x100, 0x10F]
    assert rx.recv(timeout=0.1) is None


def test_kernel_timestamps_monotonic(pair):
    tx, rx = pair
    n, batch = 300, 30  # in batches: a burst of hundreds overflows the receive buffer
    before = time.time()
    stamps = []
    for first in range(0, n, batch):
        for i in range(first, first + batch):
            tx.send(
                can.Message(arbitration_id=0x200, is_extended_id=False, data=i.to_bytes(2, "big"))
            )
        for i in range(first, first + batch):
            got = _recv(rx)
            assert int.from_bytes(got.data, "big") == i  # in order, none lost
            stamps.append(got.timestamp)
    after = time.time()
    assert all(b >= a for a, b in itertools.pairwise(stamps)), "timestamps went backwards"
    # The kernel stamps frames with the wall clock at reception.
    assert before - 0.5 <= stamps[0] <= stamps[-1] <= after + 0.5


def test_throughput_one_way():
    """Frames/s from one socket to another over about 2 s, lossless (bounded in-flight window)."""
    duration_s = 2.0
    window = 64  # frames in flight: well below what the receive buffer holds
    received = 0
    last_rx = 0.0  # time.monotonic() of the last frame received
    lock = threading.Condition()
    errors: list[str] = []
    done = threading.Event()

    with _bus() as tx, _bus() as rx:

        def receiver() -> None:
            nonlocal received, last_rx
            expected = 0
            while not done.is_set() or expected < sent_total[0]:
                msg = rx.recv(timeout=1.0)
                if msg is None:
                    if done.is_set():
                        break
                    continue
                seq = int.from_bytes(msg.data[:4], "little")
                if seq != expected:
                    errors.append(f"expected frame {expected}, got {seq}")
                    break
                expected += 1
                with lock:
                    received = expected
                    last_rx = time.monotonic()
                    lock.notify()

        sent_total = [0]
        thread = threading.Thread(target=receiver, daemon=True)
        thread.start()
        payload_tail = bytes(4)
        start = time.monotonic()
        end = start + duration_s
        seq = 0
        while time.monotonic() < end and not errors:
            with lock:
                while seq - received >= window and not errors:
                    lock.wait(timeout=1.0)
            tx.send(
                can.Message(
                    arbitration_id=0x080,
                    is_extended_id=False,
                    data=seq.to_bytes(4, "little") + payload_tail,
                )
            )
            seq += 1
            sent_total[0] = seq
        done.set()
        thread.join(timeout=10)
    elapsed = last_rx - start
    assert not errors, errors
    assert received == seq, f"sent {seq}, received {received}"
    rate = received / elapsed
    print(
        f"\nvcan0 one way: {received} frames in {elapsed:.2f} s = {rate:.0f} frames/s "
        f"(8-byte classic frames, python-can, {window} in flight)"
    )
    assert rate > 100


def test_can_fd_frames():
    mtu = int((VCAN_SYSFS / "mtu").read_text())
    if mtu != 72:
        pytest.skip(f"{VCAN} has MTU {mtu}, not 72 (CAN FD): `ip link set {VCAN} mtu 72`")
    with _bus(fd=True) as tx, _bus(fd=True) as rx:
        frames = [
            can.Message(
                arbitration_id=0x123,
                is_extended_id=False,
                is_fd=True,
                bitrate_switch=True,
                data=bytes(range(64)),
            ),
            can.Message(
                arbitration_id=0x1BCDEF01,
                is_extended_id=True,
                is_fd=True,
                bitrate_switch=False,
                data=bytes(range(100, 112)),
            ),
            can.Message(
                arbitration_id=0x42,
                is_extended_id=False,
                is_fd=True,
                bitrate_switch=True,
                error_state_indicator=True,
                data=b"\xaa" * 48,
            ),
            # A classic frame on the same FD-enabled sockets.
            can.Message(arbitration_id=0x43, is_extended_id=False, data=b"\x01\x02"),
        ]
        for sent in frames:
            tx.send(sent)
        for sent in frames:
            got = _recv(rx)
            _check_same(got, sent)
            if sent.is_fd:
                assert got.bitrate_switch == sent.bitrate_switch
                assert got.error_state_indicator == sent.error_state_indicator
        assert [len(f.data) for f in frames] == [64, 12, 48, 2]


def test_rclpy_pub_sub_inside(tmp_path, monkeypatch):
    """A publisher and a subscriber node in one process exchange std_msgs/String over DDS."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String

    domain_id = 20 + os.getpid() % 80
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "ros_log"))

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        pub_node = rclpy.create_node("uml_talker", context=context)
        sub_node = rclpy.create_node("uml_listener", context=context)
        got: list[str] = []
        sub_node.create_subscription(String, "uml_chatter", lambda m: got.append(m.data), 10)
        pub = pub_node.create_publisher(String, "uml_chatter", 10)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(pub_node)
        executor.add_node(sub_node)

        start = time.monotonic()
        deadline = start + 60.0  # discovery is slow inside UML
        sent = 0
        next_pub = start
        while len(got) < 3 and time.monotonic() < deadline:
            if time.monotonic() >= next_pub:
                pub.publish(String(data=f"hello {sent}"))
                sent += 1
                next_pub += 0.1
            executor.spin_once(timeout_sec=0.1)
        elapsed = time.monotonic() - start
        executor.shutdown()
        pub_node.destroy_node()
        sub_node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    assert len(got) >= 3, f"received {got} of {sent} messages within 60 s"
    numbers = [int(s.split()[1]) for s in got]
    assert numbers == sorted(numbers) and all(s.startswith("hello ") for s in got)
    print(f"\nrclpy inside UML: first 3 of {sent} messages after {elapsed:.1f} s")
