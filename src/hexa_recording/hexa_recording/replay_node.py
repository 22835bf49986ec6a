"""``replay BAG``: republishes an MCAP bag's topics with their recorded timing (what
``ros2 bag play`` does, for installs without it).

``replay BAG [--rate R] [--start-offset S] [--loop] [--topics T ...] [--clock] [--delay D]``.
BAG is one ``.mcap`` file, a directory of rotated files, or several files (in order). One
publisher per topic, of the type named by the channel's schema (``pkg/msg/Type`` → ``pkg.msg``);
the recorded serialized bytes are published as they are (no deserialization). A topic whose type
cannot be imported is reported on stderr and skipped; the others play. A thread sleeps to each
message's absolute deadline (no drift). ``--clock`` publishes ``/clock`` (rosgraph_msgs/Clock) with
the bag time of each message, just before it. QoS: reliable unless the recording's offered
profiles were all best effort; transient local if they were all transient local. At the end one
summary line goes to stdout and the exit code is 0; bad arguments exit 2. SIGINT/SIGTERM stop
playback (exit 0, with the summary). The ROS-free core is :mod:`hexa_recording.replay`.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import threading
import time
from typing import Any

import yaml

from .replay import (
    BagMessage,
    PlayStats,
    ReplayError,
    bag_files,
    bag_info,
    play,
    read_bag,
    validate,
)


def get_message(type_name: str) -> Any:
    """The Python class of ``pkg/msg/Type`` (``pkg/Type`` accepted).

    :raises ImportError: the package or the type is unknown.
    """
    parts = type_name.split("/")
    if len(parts) == 3:
        pkg, kind, name = parts
    elif len(parts) == 2:
        (pkg, name), kind = parts, "msg"
    else:
        raise ImportError(f"not a message type name: {type_name!r}")
    module = importlib.import_module(f"{pkg}.{kind}")
    try:
        return getattr(module, name)
    except AttributeError as exc:
        raise ImportError(f"{pkg}.{kind} has no type {name}") from exc


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="replay", description="Republish an MCAP bag's topics with their recorded timing."
    )
    p.add_argument("bag", nargs="+", help="an .mcap file, a directory of them, or several files")
    p.add_argument("--rate", type=float, default=1.0, help="time factor (> 0), default 1")
    p.add_argument(
        "--start-offset", type=float, default=0.0, help="start this many seconds into the bag"
    )
    p.add_argument("--loop", action="store_true", help="play again from the start, until stopped")
    p.add_argument("--topics", nargs="+", default=[], metavar="T", help="only these topics")
    p.add_argument("--clock", action="store_true", help="publish /clock with the bag time")
    p.add_argument(
        "--delay", type=float, default=0.0, help="wait this long (s) before playing (discovery)"
    )
    return p.parse_args(argv)


def _qos(qos_yaml: str) -> Any:
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    reliability, durability = ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE
    try:
        offered = yaml.safe_load(qos_yaml) if qos_yaml else None
    except yaml.YAMLError:
        offered = None
    if isinstance(offered, list) and offered and all(isinstance(o, dict) for o in offered):
        if all(str(o.get("reliability", "")).lower() == "best_effort" for o in offered):
            reliability = ReliabilityPolicy.BEST_EFFORT
        if all(str(o.get("durability", "")).lower() == "transient_local" for o in offered):
            durability = DurabilityPolicy.TRANSIENT_LOCAL
    return QoSProfile(depth=1000, reliability=reliability, durability=durability)


def main(argv: list[str] | None = None) -> int:
    sys.setswitchinterval(0.0002)
    args = parse_args(argv)
    try:
        files = bag_files(args.bag)
        info = bag_info(files, args.topics or None)
        if args.topics:
            absent = [t for t in args.topics if t not in info.types]
            if len(absent) == len(args.topics):
                raise ReplayError(f"none of the topics {args.topics} is in the bag")
            for t in absent:
                print(f"replay: warning: topic {t} is not in the bag", file=sys.stderr)
        validate(info, args.rate, args.start_offset)
        if args.delay < 0:
            raise ReplayError(f"delay must be >= 0, not {args.delay}")
    except ReplayError as exc:
        print(f"replay: error: {exc}", file=sys.stderr)
        return 2

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from hexa_runtime.dds import use_loopback

    use_loopback()  # DDS on this machine only, unless HEXA_DDS=network
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()

    def on_signal(signum: int, frame: Any) -> None:
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node = rclpy.create_node("replay")
    pubs: dict[str, Any] = {}
    skipped: list[str] = []
    for topic, type_name in sorted(info.types.items()):
        try:
            msg_type = get_message(type_name)
        except (ImportError, ValueError) as exc:
            print(
                f"replay: error: topic {topic}: unknown message type {type_name!r} ({exc}); "
                "not played",
                file=sys.stderr,
            )
            skipped.append(topic)
            continue
        pubs[topic] = node.create_publisher(msg_type, topic, _qos(info.qos.get(topic, "")))
    clock_pub = None
    clock_msg: Any = None
    if args.clock:
        from rosgraph_msgs.msg import Clock

        clock_pub = node.create_publisher(Clock, "/clock", 10)
        clock_msg = Clock()

    def publish(msg: BagMessage) -> None:
        if clock_pub is not None:
            clock_msg.clock.sec, clock_msg.clock.nanosec = divmod(msg.log_time_ns, 1_000_000_000)
            clock_pub.publish(clock_msg)
        pubs[msg.topic].publish(msg.data)

    result: dict[str, PlayStats] = {}
    errors: list[BaseException] = []
    playing = sorted(pubs)
    first_ns = info.start_ns + int(round(args.start_offset * 1e9))

    def run() -> None:
        try:
            if stop.wait(args.delay):
                result["stats"] = PlayStats(stopped=True)
                return
            result["stats"] = play(
                lambda: read_bag(files, playing, first_ns),
                publish,
                bag_start_ns=info.start_ns,
                bag_end_ns=info.end_ns,
                rate=args.rate,
                start_offset=args.start_offset,
                loop=args.loop,
                topics=playing,
                should_stop=stop.is_set,
            )
        except BaseException as exc:  # reported by the main thread
            errors.append(exc)

    rc = 0
    thread = threading.Thread(target=run, name="replay", daemon=True)
    try:
        if playing:
            thread.start()
            while thread.is_alive():
                thread.join(0.1)
        else:
            result["stats"] = PlayStats()
        if errors:
            print(f"replay: error: playback failed: {errors[0]!r}", file=sys.stderr)
            rc = 1
        if playing and not stop.is_set():
            time.sleep(0.2)  # let reliable writers hand the last messages over
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    stats = result.get("stats", PlayStats())
    print(
        f"replay: {stats.published} messages on {len(stats.counts)} topics in "
        f"{stats.elapsed_s:.3f} s (rate {args.rate:g}, offset {args.start_offset:g} s, "
        f"passes {stats.loops}, max late {stats.max_late_s * 1e3:.2f} ms"
        f"{', /clock' if args.clock else ''}"
        f"{', stopped' if stats.stopped else ''}"
        f"{', skipped ' + ','.join(skipped) if skipped else ''})",
        flush=True,
    )
    return rc


if __name__ == "__main__":
    sys.exit(main())
