"""Test helper process: the hil_bridge lifecycle node, with the simulated target (the C
firmware's executable) as a process of its own on a ``hexa_ipc`` channel, as the demo runs it.

``--monitor OUT.json`` first starts ``can_monitor.py`` on the channel (a third, passive bus
process that keeps every frame, written to OUT.json when it stops). The test talks to the node
over DDS from its own process. Exits on SIGINT/SIGTERM, or by itself after --max-seconds; the
bridge stops first (its DISABLE reaches the target), then the target (its summary line,
``hexa_target: ... frames sent N, ...``, goes to this process's stdout), then the monitor.
"""

import argparse
import signal
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter

from hexa_hil_bridge.hil_bridge_node import HilBridgeNode
from hexa_hil_bridge.ipc_bus import INTERFACE, channel_dir
from hexa_hil_bridge.target_process import TargetProcess
from hexa_runtime.dds import use_loopback

MONITOR = Path(__file__).resolve().parent / "can_monitor.py"


def start_monitor(channel: str, out: str) -> subprocess.Popen[bytes]:
    proc = subprocess.Popen([sys.executable, str(MONITOR), channel, out])
    end = time.monotonic() + 10.0
    while not any(channel_dir(channel).glob(f"{proc.pid}-*.sock")):
        if proc.poll() is not None or time.monotonic() > end:
            raise SystemExit(f"bridge_with_sim: the CAN monitor did not start ({proc.poll()})")
        time.sleep(0.005)
    return proc


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--channel", default="hexa_test")
    ap.add_argument("--max-seconds", type=float, default=60.0)
    ap.add_argument("--publish-can-frames", action="store_true")
    ap.add_argument("--monitor", default=None, help="keep every bus frame, written to this file")
    ap.add_argument(
        "--command-timeout",
        type=float,
        default=0.1,
        help="target watchdog (s); relaxed from the firmware's 20 ms: these tests share 2 cores",
    )
    ap.add_argument(
        "--silent-cycles",
        type=int,
        default=None,
        help="bridge cycles without a target frame before TARGET_SILENT (default: the node's, "
        "or a --ros-args -p silent_cycles:=N given to rclpy.init)",
    )
    args = ap.parse_args()

    sys.setswitchinterval(0.0002)  # as the nodes' main() does
    use_loopback()
    monitor = start_monitor(args.channel, args.monitor) if args.monitor else None
    # The target keeps its cycle in a process of its own, as a board does: a stall of this
    # process longer than the heartbeat watchdog (150 ms on the firmware) faults it, so that
    # one is relaxed too.
    target = TargetProcess(
        INTERFACE, args.channel, command_timeout=args.command_timeout, heartbeat_timeout=0.5
    )
    rclpy.init()
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    overrides = [
        Parameter("interface", value=INTERFACE),
        Parameter("channel", value=args.channel),
        Parameter("publish_can_frames", value=args.publish_can_frames),
        Parameter("diagnostics_period", value=0.2),
    ]
    if args.silent_cycles is not None:  # an override wins over --ros-args: only when asked
        overrides.append(Parameter("silent_cycles", value=args.silent_cycles))
    node = HilBridgeNode(parameter_overrides=overrides)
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
        sys.stdout.flush()
        target.stop()
        if monitor is not None:
            monitor.send_signal(signal.SIGTERM)
            monitor.wait(timeout=30)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
