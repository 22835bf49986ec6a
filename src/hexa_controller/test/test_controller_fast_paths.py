"""The controller node's fast paths give exactly what the reference paths give.

- ``JointStateDecoder`` (raw CDR bytes) against ``deserialize_message`` + ``_ordered``;
- the node's raw callbacks against its message callbacks (same hand-over, same rejections);
- ``Samples`` (ring buffer of loop statistics) against a plain list;
- ``make_current_thread_realtime``: SCHED_FIFO where permitted, a silent fallback where not.
"""

from __future__ import annotations

import math
import os
import threading
from typing import Any

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from hexa_controller.controller_node import JOINT_NAMES, Samples, _ordered
from hexa_runtime import realtime
from hexa_runtime.joint_state_cdr import JointStateDecoder

DECODER = JointStateDecoder(JOINT_NAMES)


def _msg(
    names: list[str] | None = None,
    position: list[float] | None = None,
    velocity: list[float] | None = None,
    effort: list[float] | None = None,
    frame_id: str = "",
    stamp: tuple[int, int] = (0, 0),
) -> JointState:
    m = JointState()
    m.header.frame_id = frame_id
    m.header.stamp.sec, m.header.stamp.nanosec = stamp
    m.name = list(JOINT_NAMES) if names is None else names
    m.position = [0.1 * i - 0.25 for i in range(6)] if position is None else position
    m.velocity = [0.5 - 0.2 * i for i in range(6)] if velocity is None else velocity
    m.effort = [] if effort is None else effort
    return m


def _reference_setpoint(m: JointState) -> tuple[list[float], list[float] | None] | None:
    """What ControllerNode._on_setpoint hands over (None: rejected)."""
    pos = _ordered(m, "position")
    if pos is None:
        return None
    return pos, (_ordered(m, "velocity") if len(m.velocity) else None)


def _reference_state(m: JointState) -> tuple[list[float], list[float]] | None:
    pos, vel = _ordered(m, "position"), _ordered(m, "velocity")
    return None if pos is None or vel is None else (pos, vel)


def _same(a: Any, b: Any) -> bool:
    """Equal, NaN included, and the same float bits (not just ==)."""
    if a is None or b is None:
        return a is b
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return x.shape == y.shape and x.tobytes() == y.tobytes()


NAN, INF = math.nan, math.inf
P6 = [0.1 * i - 0.25 for i in range(6)]
REVERSED = list(reversed(JOINT_NAMES))

# (message, the fast path takes it)
CASES = [
    (_msg(), True),
    (_msg(velocity=[]), True),
    (_msg(effort=[1.0] * 6), True),
    (_msg(position=[NAN, INF, -INF, -0.0, 1e-300, 3.14159]), True),
    (_msg(velocity=[NAN] * 6), True),
    (_msg(stamp=(1_700_000_000, 999_999_999)), True),
    *[(_msg(frame_id="x" * k), True) for k in range(1, 10)],  # every alignment of what follows
    (_msg(names=REVERSED), False),  # another order: the reference reorders
    (_msg(names=REVERSED, velocity=[]), False),
    (_msg(names=list(JOINT_NAMES[:5])), False),  # a name missing
    (_msg(names=list(JOINT_NAMES[:5]) + ["drive_x"]), False),  # a wrong name
    (_msg(names=list(JOINT_NAMES[:5]) + ["drive_b3x"]), False),  # a longer name
    (_msg(names=list(JOINT_NAMES[:5]) + ["drive_b"]), False),  # a shorter name
    (_msg(names=list(JOINT_NAMES) + ["drive_a1"]), False),  # seven names
    (_msg(position=P6[:5]), False),  # fewer positions than names
    (_msg(position=P6 + [0.0]), False),
    (_msg(velocity=[0.0] * 3), False),  # setpoint: velocity ignored; state: rejected
    (_msg(names=[], position=[], velocity=[]), False),
]


@pytest.mark.parametrize(("msg", "fast"), CASES)
def test_decoder_matches_the_reference_or_declines(msg: JointState, fast: bool) -> None:
    buf = serialize_message(msg)
    got = DECODER.decode(buf)
    assert (got is not None) == fast
    back = deserialize_message(buf, JointState)
    if got is not None:
        ref = _reference_setpoint(back)
        assert ref is not None and _same(got[0], ref[0]) and _same(got[1], ref[1])
        assert all(type(v) is float for v in got[0])


def _deserializes(buf: bytes) -> bool:
    try:
        deserialize_message(buf, JointState)
    except Exception:  # noqa: BLE001 - whatever rclpy raises for bad bytes
        return False
    return True


@pytest.mark.parametrize("effort", [[], [1.0] * 6])
@pytest.mark.parametrize("velocity", [[], [0.5] * 6])
def test_decoder_declines_truncated_and_foreign_bytes(
    effort: list[float], velocity: list[float]
) -> None:
    buf = serialize_message(_msg(velocity=velocity, effort=effort))
    for k in range(len(buf)):
        cut = buf[:k]
        if DECODER.decode(cut) is not None:  # only where the reference reads it too
            assert _deserializes(cut), k
    assert DECODER.decode(b"\x00\x00" + buf[2:]) is None  # big-endian encapsulation
    assert DECODER.decode(b"") is None


def test_decoder_reads_random_messages_like_deserialize() -> None:
    rng = np.random.default_rng(5)
    for _ in range(300):
        m = _msg(
            position=list(rng.normal(size=6)),
            velocity=list(rng.normal(size=6)) if rng.random() < 0.7 else [],
            frame_id="f" * int(rng.integers(0, 12)),
            stamp=(int(rng.integers(0, 2**31)), int(rng.integers(0, 10**9))),
        )
        got = DECODER.decode(serialize_message(m))
        ref = _reference_setpoint(m)
        assert got is not None and ref is not None
        assert _same(got[0], ref[0]) and _same(got[1], ref[1])


# --------------------------------------------------------------------------- the node's callbacks
@pytest.fixture(scope="module")
def node(tmp_path_factory):  # type: ignore[no-untyped-def]
    import rclpy
    from rclpy.parameter import Parameter

    from hexa_controller.controller_node import ControllerNode
    from hexa_runtime.dds import use_loopback

    use_loopback()
    os.environ["ROS_LOG_DIR"] = str(tmp_path_factory.mktemp("ros_log"))
    ctx = rclpy.Context()
    # a domain of its own, outside the live tests' 20..99: this deterministic test may run
    # beside them (make test runs the two kinds side by side: docs/testing.md)
    rclpy.init(context=ctx, domain_id=10 + os.getpid() % 10)
    n = ControllerNode(
        context=ctx,
        parameter_overrides=[
            Parameter("manage_bridge", value=False),
            Parameter("diagnostics_period", value=3600.0),
        ],
    )
    yield n
    n.shutdown()
    n.destroy_node()
    rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize(("msg", "fast"), CASES)
def test_raw_callbacks_hand_over_what_the_message_callbacks_do(
    node: Any, msg: JointState, fast: bool
) -> None:
    buf = serialize_message(msg)
    results = []
    for feed in (
        lambda: (node._on_setpoint(msg), node._on_state(msg)),
        lambda: (node._on_setpoint_raw(buf), node._on_state_raw(buf)),
    ):
        with node.lock:
            node._setpoint = node._state = None
        rejected = node.rejected_inputs
        feed()
        with node.lock:
            sp, st = node._setpoint, node._state
        results.append((sp, st, node.rejected_inputs - rejected))
    (sp_ref, st_ref, rej_ref), (sp_raw, st_raw, rej_raw) = results
    assert rej_raw == rej_ref
    for ref, raw in ((sp_ref, sp_raw), (st_ref, st_raw)):
        assert (ref is None) == (raw is None)
        if ref is not None:
            assert _same(ref[0], raw[0]) and _same(ref[1], raw[1])
            assert isinstance(raw[2], float)  # the receive time (time.monotonic)
    assert _same(None if sp_ref is None else sp_ref[0], (_reference_setpoint(msg) or [None])[0])
    assert (st_ref is None) == (_reference_state(msg) is None)


def test_raw_callback_rejects_bytes_that_are_no_joint_state(node: Any) -> None:
    before = node.rejected_inputs
    node._on_state_raw(b"\x00\x01\x00\x00\xff")
    node._on_setpoint_raw(b"garbage")
    assert node.rejected_inputs == before + 2


def test_node_reports_how_its_cycle_thread_is_scheduled(node: Any) -> None:
    for _ in range(100):
        if node.loop_scheduling != "starting":
            break
        threading.Event().wait(0.01)
    assert node.loop_scheduling.startswith(("SCHED_FIFO", "normal scheduling"))
    assert len(node.periods) > 0


# --------------------------------------------------------------------------- Samples
@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 20, 33])
def test_samples_ring_keeps_the_newest_in_order(n: int) -> None:
    s, ref = Samples(capacity=8), []
    for k in range(n):
        s.append(float(k))
        ref.append(float(k))
    assert len(s) == min(n, 8)
    assert s.recent().tolist() == ref[-8:] if n else s.recent().tolist() == []
    for m in (0, 1, 3, 8, 100):
        assert s.recent(m).tolist() == (ref[-8:][-m:] if m else [])
    s.clear()
    assert len(s) == 0 and s.recent().tolist() == []
    s.append(99.0)
    assert s.recent().tolist() == [99.0]


# --------------------------------------------------------------------------- scheduling
def _in_thread(fn: Any) -> Any:
    out: list[Any] = []
    t = threading.Thread(target=lambda: out.append(fn()))
    t.start()
    t.join()
    return out[0]


def test_realtime_request_falls_back_silently_when_not_permitted(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def refuse(*args: Any) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    note = _in_thread(lambda: realtime.make_current_thread_realtime(50))
    assert note.startswith("normal scheduling: SCHED_FIFO 50 not permitted")
    assert "timer slack 1 ns" in note


def test_realtime_request_can_be_switched_off(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(realtime.ENV_SWITCH, "0")
    note, policy = _in_thread(
        lambda: (realtime.make_current_thread_realtime(50), os.sched_getscheduler(0))
    )
    assert note.startswith("normal scheduling: SCHED_FIFO off") and policy == os.SCHED_OTHER


def test_realtime_request_where_permitted() -> None:
    note, policy = _in_thread(
        lambda: (realtime.make_current_thread_realtime(10), os.sched_getscheduler(0))
    )
    if note.startswith("SCHED_FIFO"):
        assert policy == os.SCHED_FIFO
    else:  # an unprivileged account: the fallback, never an exception
        assert note.startswith("normal scheduling") and policy == os.SCHED_OTHER
    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # the calling thread is untouched


def test_configure_process_sets_the_switch_interval_and_freezes_the_collector() -> None:
    import gc
    import sys

    from hexa_controller import controller_node as cn

    interval = sys.getswitchinterval()
    try:
        cn.configure_process()
        assert sys.getswitchinterval() == pytest.approx(cn.SWITCH_INTERVAL)
        assert gc.get_freeze_count() > 1000
    finally:
        sys.setswitchinterval(interval)
        gc.unfreeze()
