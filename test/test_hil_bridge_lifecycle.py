"""hil_bridge lifecycle transitions in one process (virtual bus): configure opens the bus,
activate starts the exchange, deactivate stops commanding, cleanup closes the bus, and the node
can be configured again."""

from __future__ import annotations

import os

import can
import pytest
import rclpy
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter

from hexa_hil_bridge import protocol as p
from hexa_hil_bridge.hil_bridge_node import HilBridgeNode

OK = TransitionCallbackReturn.SUCCESS


def test_lifecycle_round_trip(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path))
    ch = f"hexa_lifecycle_{os.getpid()}"
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=20 + (os.getpid() + 71) % 80)
    listener = can.Bus(interface="virtual", channel=ch)
    node = HilBridgeNode(
        context=ctx,
        parameter_overrides=[
            Parameter("interface", value="virtual"),
            Parameter("channel", value=ch),
        ],
    )
    try:
        for _ in range(2):  # the whole cycle twice: cleanup leaves the node re-configurable
            assert node.trigger_configure() == OK
            assert node.bus is not None and node.core is not None and node.runner is None
            assert node.trigger_activate() == OK
            assert node.runner is not None and node.runner.running
            # the cycle thread asked for SCHED_FIFO 50 (realtime_priority) and says how it went
            assert node.runner.priority == 50
            hb = None
            while hb is None:
                m = listener.recv(timeout=2.0)
                assert m is not None, "no heartbeat on the bus after activate"
                if m.arbitration_id == p.ID_HEARTBEAT:
                    hb = p.decode(m.arbitration_id, bytes(m.data))
            sched = node.runner.scheduling  # the thread has cycled: it has said
            assert sched == "SCHED_FIFO 50" or sched.startswith("normal scheduling: "), sched
            assert node.trigger_deactivate() == OK
            assert node.runner is None and node.core is not None and not node.core.active
            # The last frame on the bus asks the target for DISABLE.
            last = None
            while (m := listener.recv(timeout=0.2)) is not None:
                last = m
            assert last is not None and last.arbitration_id == p.ID_HEARTBEAT
            final = p.decode(last.arbitration_id, bytes(last.data))
            assert isinstance(final, p.Heartbeat) and final.mode == p.Mode.DISABLE
            assert node.trigger_cleanup() == OK
            assert node.bus is None and node.core is None
    finally:
        node._teardown()
        node.destroy_node()
        listener.shutdown()
        rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize(
    "bad", [Parameter("cycle_rate", value=0.0), Parameter("realtime_priority", value=100)]
)
def test_bad_parameters_fail_configure(tmp_path, monkeypatch, bad) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path))
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=20 + (os.getpid() + 73) % 80)
    node = HilBridgeNode(
        context=ctx,
        parameter_overrides=[Parameter("interface", value="virtual"), bad],
    )
    try:
        assert node.trigger_configure() != OK
        assert node.bus is None
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
