"""Controller loop benchmark: ``python -m bench.controller_loop`` (a command, not a test).

Runs the real ``controller`` node (its deadline thread) for ``--seconds`` at each rate, fed with
drive states and setpoints at 500 Hz by a node in another process, and — in a separate run
with the same feed — a plain rclpy timer at the same rate as the reference. Reports the period
error p50/p99/max, the share of periods longer than two, missed ticks and the process CPU (user +
system time / wall time) of each run. Goal (issue 5): 1 kHz held with p99 <= 150 us and < 0.1 %
of the periods longer than two. Both runs get the controller's process settings
(``controller_node.configure_process``: switch interval, frozen GC); the controller's cycle thread
also asks for SCHED_FIFO as in the node (``HEXA_CONTROLLER_REALTIME=0``: not). A third run
(``--no-floor``: skipped) measures the machine's floor: a bare thread sleeping to deadlines the
same way, at the same priority, without ROS, feed or GIL contention. ``--repeat N`` repeats the
runs N times per rate and prints the median and range of the p99s: on a shared 2-core machine
single runs are noisy; the load average before each repetition and the CPU steal time during
each run are printed.
"""

from __future__ import annotations

import argparse
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import module_cmd, print_header, subprocess_env, write_json


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


_TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def _steal() -> float:
    """CPU time (s, all CPUs) the hypervisor gave to others while this VM wanted to run, from
    /proc/stat; 0 on bare metal or where absent. Meanwhile no thread of this VM runs."""
    try:
        fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()
        return int(fields[8]) / _TICK if len(fields) > 8 else 0.0
    except (OSError, ValueError):
        return 0.0


def _stats(periods: Any, rate: float, seconds: float, ticks: int) -> dict[str, Any]:
    p = np.asarray(periods)
    err = np.abs(p - 1.0 / rate)
    return {
        "error_p50_us": float(np.percentile(err, 50) * 1e6),
        "error_p99_us": float(np.percentile(err, 99) * 1e6),
        "error_max_us": float(err.max() * 1e6),
        "over_2x_percent": float(100.0 * np.mean(p > 2.0 / rate)),
        "ticks_missed": int(round(seconds * rate)) - ticks,
    }


def run(rate: float, seconds: float, reference: bool, executor: str = "events") -> dict[str, Any]:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from hexa_controller.controller_node import JOINT_NAMES, ControllerNode, configure_process
    from hexa_runtime.joint_state_cdr import JointStateDecoder

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    # The feed comes from another process, as in the suite (bridge and ik_service are processes
    # of their own): a feeder thread here would compete for this process's GIL.
    feeder = subprocess.Popen(module_cmd("controller_feeder"), env=subprocess_env())
    nodes: list[Any] = []
    ticks: list[float] = []
    ctrl = None
    if reference:
        ref = rclpy.create_node("bench_timer", context=ctx)
        ref.create_timer(1.0 / rate, lambda: ticks.append(time.monotonic()))
        # The same subscriptions as the controller (raw, the same decoding), so the executor has
        # the same work to do.
        dec = JointStateDecoder(JOINT_NAMES)
        got: list[Any] = [None]

        def take(buf: Any) -> None:
            got[0] = dec.decode(buf)

        for topic in ("/hexa/drive_setpoints", "/hexa/drive_states"):
            ref.create_subscription(JointState, topic, take, 10, raw=True)
        nodes.append(ref)
    else:
        ctrl = ControllerNode(
            context=ctx,
            parameter_overrides=[
                Parameter("rate_hz", value=rate),
                Parameter("manage_bridge", value=False),
            ],
        )
        nodes.append(ctrl)
    configure_process()  # the process settings of controller_node.main(), in both runs
    ex = (EventsExecutor if executor == "events" else SingleThreadedExecutor)(context=ctx)
    for n in nodes:
        ex.add_node(n)
    try:
        end = time.monotonic() + 1.0  # settle
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        if ctrl is not None:
            ctrl.periods.clear()
        ticks.clear()
        c0, s0, w0 = _cpu(), _steal(), time.monotonic()
        end = w0 + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        wall = time.monotonic() - w0
        cpu = (_cpu() - c0) / wall
        steal = (_steal() - s0) / wall
        if ctrl is not None:
            periods = ctrl.periods.recent()
            out = _stats(periods, rate, seconds, len(periods) + 1)
            out["overruns"] = ctrl.overruns
            e = ctrl.exec_times.recent(len(periods))
            out["exec_p50_us"] = float(np.percentile(e, 50) * 1e6)
            out["exec_p99_us"] = float(np.percentile(e, 99) * 1e6)
            out["loop_scheduling"] = ctrl.loop_scheduling
        else:
            out = _stats(np.diff(ticks), rate, seconds, len(ticks))
        out["cpu_percent"] = 100.0 * cpu
        out["steal_percent"] = 100.0 * steal  # of one CPU, like cpu_percent
        return out
    finally:
        feeder.send_signal(signal.SIGINT)
        try:
            feeder.wait(timeout=5)
        except subprocess.TimeoutExpired:
            feeder.kill()
        if ctrl is not None:
            ctrl.shutdown()
        ex.shutdown()
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def run_floor(rate: float, seconds: float) -> dict[str, Any]:
    """The machine's own floor: a bare thread sleeping to absolute deadlines, as the controller's
    cycle thread does (same SCHED_FIFO request), with no ROS, no feed and no other thread
    wanting the GIL. What is left is the kernel's (and the hypervisor's) wake-up jitter."""
    import threading

    from hexa_controller.controller_node import LOOP_PRIORITY
    from hexa_runtime.realtime import make_current_thread_realtime

    starts: list[float] = []
    note: list[str] = []

    def loop() -> None:
        note.append(make_current_thread_realtime(LOOP_PRIORITY))
        dt = 1.0 / rate
        deadline = time.monotonic() + 1.0  # start after 1 s, as the others measure after 1 s
        end = deadline + seconds
        while deadline < end:
            deadline += dt
            delay = deadline - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            starts.append(time.monotonic())

    c0, s0, w0 = _cpu(), _steal(), time.monotonic()
    thread = threading.Thread(target=loop, name="floor_loop")
    thread.start()
    thread.join()
    wall = time.monotonic() - w0
    out = _stats(np.diff(starts), rate, seconds, len(starts))
    out["cpu_percent"] = 100.0 * (_cpu() - c0) / wall
    out["steal_percent"] = 100.0 * (_steal() - s0) / wall
    out["loop_scheduling"] = note[0] if note else "?"
    return out


def _line(name: str, r: dict[str, Any]) -> str:
    return (
        f"  {name:30s}: period error p50/p99/max {r['error_p50_us']:.0f}/"
        f"{r['error_p99_us']:.0f}/{r['error_max_us']:.0f} us, > 2 periods "
        f"{r['over_2x_percent']:.3f} %, ticks missed {r['ticks_missed']}, "
        f"CPU {r['cpu_percent']:.1f} % (steal {r['steal_percent']:.1f} %)"
    )


def _goal(r: dict[str, Any]) -> bool:
    return bool(r["error_p99_us"] <= 150 and r["over_2x_percent"] < 0.1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench.controller_loop", description=__doc__)
    ap.add_argument("--seconds", type=float, default=30.0, help="length of each run")
    ap.add_argument("--rates", default="500,1000")
    ap.add_argument(
        "--repeat",
        type=int,
        default=1,
        help="pairs of runs (controller, then timer) per rate; prints median and range of p99",
    )
    ap.add_argument(
        "--no-floor",
        dest="floor",
        action="store_false",
        help="skip the third run of each repetition: a bare deadline thread without ROS",
    )
    ap.add_argument("--json", type=Path)
    ap.add_argument(
        "--executor",
        choices=("events", "single"),
        default="events",
        help="executor of the run (the nodes use EventsExecutor.spin_once)",
    )
    args = ap.parse_args(argv)
    print_header("controller loop")
    from hexa_runtime.dds import use_loopback

    use_loopback()  # DDS on this machine only
    rows = []
    ok = True
    for rate in (float(r) for r in args.rates.split(",")):
        print(
            f"--- {rate:.0f} Hz, {args.seconds:g} s per run, fed with states and setpoints at "
            f"500 Hz, {args.executor} executor"
        )
        pairs = []
        floors: list[float] = []
        for k in range(args.repeat):
            load = os.getloadavg()
            c = run(rate, args.seconds, reference=False, executor=args.executor)
            t = run(rate, args.seconds, reference=True, executor=args.executor)
            f = run_floor(rate, args.seconds) if args.floor else None
            c["load_average_1min"] = t["load_average_1min"] = load[0]
            pairs.append((c, t))
            row = {"rate_hz": rate, "run": k, "controller": c, "rclpy_timer": t}
            if f is not None:
                row["bare_thread"] = f
                floors.append(f["error_p99_us"])
            rows.append(row)
            print(f"  run {k + 1}/{args.repeat}, load average {load[0]:.2f} (1 min) before it")
            print(_line("controller (deadline thread)", c))
            print(_line("plain rclpy timer (reference)", t))
            if f is not None:
                print(_line("bare thread, no ROS (floor)", f))
            print(
                f"  controller execution time p50/p99 {c['exec_p50_us']:.0f}/"
                f"{c['exec_p99_us']:.0f} us; cycle thread: {c['loop_scheduling']}"
            )
        cp = [c["error_p99_us"] for c, _ in pairs]
        tp = [t["error_p99_us"] for _, t in pairs]
        if args.repeat > 1:
            print(
                f"  p99 over {args.repeat} runs, median (min-max): controller "
                f"{np.median(cp):.0f} ({min(cp):.0f}-{max(cp):.0f}) us, plain timer "
                f"{np.median(tp):.0f} ({min(tp):.0f}-{max(tp):.0f}) us"
                + (
                    f", bare thread {np.median(floors):.0f} ({min(floors):.0f}-"
                    f"{max(floors):.0f}) us"
                    if floors
                    else ""
                )
            )
        if rate >= 1000:
            met = sum(_goal(c) for c, _ in pairs)
            median_met = bool(
                np.median(cp) <= 150 and np.median([c["over_2x_percent"] for c, _ in pairs]) < 0.1
            )
            ok &= median_met
            print(
                f"  goal at 1 kHz (p99 <= 150 us, < 0.1 % over two periods): met in {met} of "
                f"{args.repeat} runs; on the medians: {'met' if median_met else 'MISSED'}"
            )
    if args.json:
        write_json(args.json, rows)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
