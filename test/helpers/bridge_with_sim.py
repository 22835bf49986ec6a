"""Test helper process: the hil_bridge lifecycle node and target_sim on one python-can virtual bus.

The target is the C firmware through ctypes (TargetSim(impl="c")).

A virtual bus only connects buses of one process, so both live here; the test talks to the node
over DDS from its own process. Exits on SIGINT/SIGTERM, or by itself after --max-seconds.
"""

import argparse
import dataclasses
import signal
import sys
import time

import can
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter

from hexa_hil_bridge.hil_bridge_node import HilBridgeNode
from hexa_hil_bridge.target_sim import REALTIME_PRIORITY, TargetConfig, TargetSim
from hexa_kinematics.dds import use_loopback


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--channel", default="hexa_test")
    ap.add_argument("--max-seconds", type=float, default=60.0)
    ap.add_argument("--publish-can-frames", action="store_true")
    ap.add_argument(
        "--command-timeout",
        type=float,
        default=0.1,
        help="target watchdog (s); relaxed from the firmware's 20 ms: these tests share 2 cores",
    )
    args = ap.parse_args()

    sys.setswitchinterval(0.0002)  # as the nodes' main() does
    use_loopback()
    rclpy.init()
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    target_bus = can.Bus(interface="virtual", channel=args.channel)
    config = TargetConfig()
    config = dataclasses.replace(
        config, firmware=dataclasses.replace(config.firmware, command_timeout=args.command_timeout)
    )
    # The C firmware through ctypes: it releases the GIL while it steps, so the bridge's threads
    # in this one interpreter wait less (the Python one made its feedback tens of ms late on a
    # loaded CI machine: test_record_roundtrip, test_hil_bridge_dds).
    sim = TargetSim(target_bus, config, impl="c")
    # above the bridge's cycle thread (SCHED_FIFO 50), as in the all-in-one runner: the simulated
    # DSP keeps its cycle
    sim.start(priority=REALTIME_PRIORITY)
    node = HilBridgeNode(
        parameter_overrides=[
            Parameter("interface", value="virtual"),
            Parameter("channel", value=args.channel),
            Parameter("publish_can_frames", value=args.publish_can_frames),
            Parameter("diagnostics_period", value=0.2),
        ]
    )
    executor = EventsExecutor()
    executor.add_node(node)
    node.trigger_configure()
    node.trigger_activate()
    print("bridge_with_sim: ready", flush=True)
    deadline = time.monotonic() + args.max_seconds
    try:
        while rclpy.ok() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node._teardown()
        sim.stop()
        print(sim.summary(), flush=True)
        target_bus.shutdown()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
