"""Controller loop benchmark: ``python -m hexa_controller.bench_loop`` (a command, not a test).

Runs the real ``controller`` node (its deadline thread) for ``--seconds`` at each rate, fed with
drive states and setpoints at 500 Hz by a node in another process, and — in a separate run
with the same feed — a plain rclpy timer at the same rate as the reference. Reports the period
error p50/p99/max, the share of periods longer than two, missed ticks and the process CPU (user +
system time / wall time) of each run. Goal (issue 5): 1 kHz held with p99 <= 150 us and < 0.1 %
of the periods longer than two.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

FEEDER = """
import time, rclpy
from sensor_msgs.msg import JointState
rclpy.init()
n = rclpy.create_node("bench_feeder")
sp = n.create_publisher(JointState, "/hexa/drive_setpoints", 10)
st = n.create_publisher(JointState, "/hexa/drive_states", 10)
m = JointState()
m.name = ["drive_a1", "drive_b1", "drive_a2", "drive_b2", "drive_a3", "drive_b3"]
m.position = [0.1 * i for i in range(6)]
m.velocity = [0.0] * 6
t0, k = time.monotonic(), 0
try:
    while True:
        k += 1
        d = t0 + k * 0.002 - time.monotonic()
        if d > 0:
            time.sleep(d)
        sp.publish(m)
        st.publish(m)
except KeyboardInterrupt:
    pass
"""


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _stats(periods: Any, rate: float, seconds: float, ticks: int) -> dict[str, float]:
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

    from .controller_node import ControllerNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    # The feed comes from another process, as in the suite (bridge and ik_service are processes
    # of their own): a feeder thread here would compete for this process's GIL.
    feeder = subprocess.Popen([sys.executable, "-c", FEEDER], env=os.environ.copy())
    nodes: list[Any] = []
    ticks: list[float] = []
    ctrl = None
    if reference:
        ref = rclpy.create_node("bench_timer", context=ctx)
        ref.create_timer(1.0 / rate, lambda: ticks.append(time.monotonic()))
        # The same subscriptions as the controller, so the executor has the same work to do.
        got: list[Any] = []
        ref.create_subscription(JointState, "/hexa/drive_setpoints", got.append, 10)
        ref.create_subscription(JointState, "/hexa/drive_states", lambda m: got.clear(), 10)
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
        c0, w0 = _cpu(), time.monotonic()
        end = w0 + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        cpu = (_cpu() - c0) / (time.monotonic() - w0)
        if ctrl is not None:
            periods = list(ctrl.periods)
            out = _stats(periods, rate, seconds, len(periods) + 1)
            out["overruns"] = ctrl.overruns
            e = np.asarray(ctrl.exec_times[-len(periods) :])
            out["exec_p50_us"] = float(np.percentile(e, 50) * 1e6)
            out["exec_p99_us"] = float(np.percentile(e, 99) * 1e6)
        else:
            out = _stats(np.diff(ticks), rate, seconds, len(ticks))
        out["cpu_percent"] = 100.0 * cpu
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="hexa_controller.bench_loop", description=__doc__)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--rates", default="500,1000")
    ap.add_argument("--json", type=Path)
    ap.add_argument(
        "--executor",
        choices=("events", "single"),
        default="events",
        help="executor of the run (the nodes use EventsExecutor.spin_once)",
    )
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    sys.setswitchinterval(0.0002)  # as controller_node.main() does
    rows = []
    ok = True
    for rate in (float(r) for r in args.rates.split(",")):
        c = run(rate, args.seconds, reference=False, executor=args.executor)
        t = run(rate, args.seconds, reference=True, executor=args.executor)
        rows.append({"rate_hz": rate, "controller": c, "rclpy_timer": t})
        print(
            f"--- {rate:.0f} Hz, {args.seconds:.0f} s, fed with states and setpoints at 500 Hz, "
            f"{args.executor} executor"
        )
        for name, r in (("controller (deadline thread)", c), ("plain rclpy timer (reference)", t)):
            print(
                f"  {name:30s}: period error p50/p99/max {r['error_p50_us']:.0f}/"
                f"{r['error_p99_us']:.0f}/{r['error_max_us']:.0f} us, > 2 periods "
                f"{r['over_2x_percent']:.3f} %, ticks missed {r['ticks_missed']}, "
                f"CPU {r['cpu_percent']:.1f} %"
            )
        print(
            f"  controller execution time p50/p99 {c['exec_p50_us']:.0f}/{c['exec_p99_us']:.0f} us"
        )
        if rate >= 1000:
            met = c["error_p99_us"] <= 150 and c["over_2x_percent"] < 0.1
            ok &= met
            print(
                f"  goal at 1 kHz (p99 <= 150 us, < 0.1 % over two periods): "
                f"{'met' if met else 'MISSED'}"
            )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
