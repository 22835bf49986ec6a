"""Part 2 of bench.recorder: the recorder process over DDS against a bare subscriber.

Also the two helper roles it starts: ``python -m bench.recorder.dds --publisher|--counter``.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from bench.common import module_cmd, subprocess_env
from hexa_runtime.ros_main import stop_process as stop

from .procs import bag_messages, cpu_seconds, recorder_cmd, ros_env, start
from .report import fmt, spread
from .writer import samples

DDS_QOS_DEPTH = 1000


def publisher_main(rate: float, seconds: float, topic: str) -> int:
    """The publisher process of the dds part: pre-serialized JointStates at ``rate`` (0: max).

    Prints ``start`` when it begins publishing, ``end`` when it stops, then a JSON line."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    data = samples("JointState")
    rclpy.init()
    node = rclpy.create_node("bench_recorder_publisher")
    qos = QoSProfile(depth=DDS_QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(JointState, topic, qos)
    end = time.monotonic() + 30.0
    while pub.get_subscription_count() == 0:
        if time.monotonic() > end:
            print(json.dumps({"error": "no subscriber"}), flush=True)
            return 3
        time.sleep(0.05)
    time.sleep(0.5)  # the subscription is fully matched
    print("start", flush=True)
    cpu0 = time.process_time()
    sent, m = 0, len(data)
    publish = pub.publish  # bytes: rclpy publishes them as they are (publish_raw)
    t0 = time.monotonic()
    while (now := time.monotonic()) - t0 < seconds:
        due = int((now - t0) * rate) if rate > 0 else sent + 200
        while sent < due:
            publish(data[sent % m])
            sent += 1
        if rate > 0:
            time.sleep(0.0005)
    elapsed = time.monotonic() - t0
    cpu = time.process_time() - cpu0
    print("end", flush=True)
    time.sleep(1.5)  # reliable delivery of the tail before the participant goes away
    print(json.dumps({"sent": sent, "seconds": elapsed, "cpu_seconds": cpu}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def counter_main(topic: str) -> int:
    """The reference subscriber of the dds part: the recorder's subscription (raw, reliable,
    depth 1000, EventsExecutor.spin_once, 0.2 ms switch interval), counting only."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    sys.setswitchinterval(0.0002)
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stopped = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stopped.update(now=True))
    node = rclpy.create_node("bench_recorder_counter")
    got = {"n": 0, "first": 0, "last": 0}

    def on_message(data: bytes) -> None:
        now = time.time_ns()
        if not got["n"]:
            got["first"] = now
        got["n"] += 1
        got["last"] = now

    qos = QoSProfile(depth=DDS_QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(JointState, topic, on_message, qos, raw=True)
    executor = EventsExecutor()
    executor.add_node(node)
    while not stopped["now"]:
        executor.spin_once(timeout_sec=0.1)
    span = (got["last"] - got["first"]) * 1e-9
    print(json.dumps({"received": got["n"], "span": span}), flush=True)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def dds_run(
    rate: float, seconds: float, subscriber: str, domain_id: int, d: Path
) -> dict[str, float]:
    """One publisher run against ``subscriber`` (``recorder`` or ``bare subscriber``)."""
    topic = "/bench/joint_states"
    d.mkdir()
    env = ros_env(domain_id, d / "ros_log")
    load = os.getloadavg()[0]
    me = module_cmd("recorder.dds")
    env = subprocess_env(env)
    sub: subprocess.Popen[Any]
    if subscriber == "recorder":
        sub = start(recorder_cmd(d / "bag", [topic]), env, d / "recorder.out")
    else:
        sub = subprocess.Popen(
            [*me, "--counter", "--topic", topic], stdout=subprocess.PIPE, env=env, text=True
        )
    pub_cmd = [*me, "--publisher", "--rate", str(rate), "--dds-seconds", str(seconds),
               "--topic", topic]  # fmt: skip
    pub = subprocess.Popen(pub_cmd, stdout=subprocess.PIPE, env=env, text=True)
    assert pub.stdout is not None
    try:
        first = pub.stdout.readline().strip()
        if first != "start":
            raise RuntimeError(f"publisher: {first or pub.stdout.read()}")
        cpu0, t0 = cpu_seconds(sub.pid), time.monotonic()
        pub.stdout.readline()  # "end"
        # the subscriber's CPU over the publishing time, plus 0.5 s for what it still has queued
        time.sleep(0.5)
        sub_cpu = cpu_seconds(sub.pid) - cpu0
        wall = time.monotonic() - t0 - 0.5
        res = json.loads(pub.stdout.read().strip().splitlines()[-1])
        pub.wait(timeout=30)
    finally:
        if pub.poll() is None:
            stop(pub)
        stop(sub)
    if subscriber == "recorder":
        times = sorted(t for _t, t in bag_messages(d / "bag"))
        received = len(times)
        span = (times[-1] - times[0]) * 1e-9 if received > 1 else float("nan")
    else:
        assert sub.stdout is not None
        got = json.loads(sub.stdout.read().strip().splitlines()[-1])
        received, span = got["received"], got["span"]
    return {
        "published": res["sent"],
        "published_per_s": res["sent"] / res["seconds"],
        "received": received,
        "received_per_s": received / span if span > 0 else float("nan"),
        "lost": res["sent"] - received,
        "subscriber_cpu_percent": 100.0 * sub_cpu / wall,
        "publisher_cpu_percent": 100.0 * res["cpu_seconds"] / res["seconds"],
        "load1": load,
    }


def bench_dds(
    rates: list[float], seconds: float, repeats: int, domain_id: int, tmp: Path
) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    print(f"\n== recorder over DDS: JointState (reliable, depth {DDS_QOS_DEPTH}), {seconds:g} s "
          f"per run, {repeats} repeats, median [min-max]; 'received' = in the bag for the "
          "recorder")  # fmt: skip
    print(f"{'subscriber':16s} {'offered/s':>9s} {'published/s':>24s} {'received/s':>24s}"
          f" {'lost':>22s} {'subscriber CPU %':>18s} {'publisher CPU %':>18s}"
          f" {'load':>5s}")  # fmt: skip
    cases = [("recorder", r) for r in rates] + [("bare subscriber", r) for r in rates if r <= 0]
    for subscriber, rate in cases:
        runs = [
            dds_run(rate, seconds, subscriber, domain_id, tmp / f"dds_{subscriber[0]}{rate:g}_{r}")
            for r in range(repeats)
        ]
        row: dict[str, Any] = {"subscriber": subscriber, "offered_per_s": rate, "runs": runs}
        for key in runs[0]:
            row[key] = spread([x[key] for x in runs])
        rows.append(row)
        print(
            f"{subscriber:16s} {'max' if rate <= 0 else f'{rate:,.0f}':>9s}"
            f" {fmt(row['published_per_s']):>24s} {fmt(row['received_per_s']):>24s}"
            f" {fmt(row['lost']):>22s} {fmt(row['subscriber_cpu_percent'], digits=1):>18s}"
            f" {fmt(row['publisher_cpu_percent'], digits=1):>18s} {row['load1']['median']:>5.2f}",
            flush=True,
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    """The helper roles of the dds part (started by :func:`dds_run`)."""
    ap = argparse.ArgumentParser(prog="bench.recorder.dds")
    role = ap.add_mutually_exclusive_group(required=True)
    role.add_argument("--publisher", action="store_true")
    role.add_argument("--counter", action="store_true")
    ap.add_argument("--rate", type=float, default=0.0)
    ap.add_argument("--dds-seconds", type=float, default=5.0)
    ap.add_argument("--topic", default="/bench/joint_states")
    args = ap.parse_args(argv)
    if args.publisher:
        return publisher_main(args.rate, args.dds_seconds, args.topic)
    return counter_main(args.topic)


if __name__ == "__main__":
    sys.exit(main())
