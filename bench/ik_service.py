"""ik_service benchmark: ``python -m bench.ik_service`` (a command, not a test).

The real ``ik_service`` node and a client node share one process and one executor (their traffic
still goes through DDS). Measured:
- ``/hexa/solve_ik`` round trip p50/p99, against ``std_srvs/Trigger`` served by a plain node in
  the same run (the floor of any rclpy service call here);
- goal received -> first setpoint of the motion published (inside the node), and goal published
  -> first moving setpoint received by the client;
- the setpoint stream's period at 500 Hz and 1 kHz (p50/p99/max, ticks missed), against a plain
  rclpy timer at the same rate in the same run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import print_header, write_json

#: GIL hand-over interval for processes with a real-time thread (Python's default is 5 ms: a
#: thread waking at its deadline could wait that long while another thread runs Python code).
REALTIME_SWITCH_INTERVAL = 0.0002


def _pct(v: list[float], q: float) -> float:
    if not v:
        return float("nan")
    s = sorted(v)
    return s[min(len(s) - 1, int(q / 100.0 * len(s)))]


def _stats(periods: Any, rate: float) -> dict[str, float]:
    p = np.asarray(periods)
    err = np.abs(p - 1.0 / rate)
    return {
        "period_p50_us": float(np.percentile(p, 50) * 1e6),
        "error_p50_us": float(np.percentile(err, 50) * 1e6),
        "error_p99_us": float(np.percentile(err, 99) * 1e6),
        "error_max_us": float(err.max() * 1e6),
        "over_2x_percent": float(100.0 * np.mean(p > 2.0 / rate)),
    }


def run(rate: float, seconds: float, calls: int) -> dict[str, Any]:
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from hexa_kinematics.geometry import Geometry
    from hexa_kinematics.ik_service_node import IkServiceNode, pose_to_msg
    from hexa_kinematics.pose import Pose
    from hexa_msgs_py.srv import SolveIK

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = IkServiceNode(
        context=ctx,
        parameter_overrides=[
            Parameter("control_rate", value=rate),
            Parameter("marker_rate", value=0.0),
            # no drives here: a goal ends when its setpoints do, not on a measured arrival
            Parameter("confirm_arrival", value=False),
        ],
    )
    client = rclpy.create_node("bench_client", context=ctx)
    ref = rclpy.create_node("bench_reference", context=ctx)
    ticks: list[float] = []
    ref.create_timer(1.0 / rate, lambda: ticks.append(time.monotonic()))
    ref.create_service(Trigger, "/bench/trigger", lambda req, res: res)
    ex = EventsExecutor(context=ctx)  # as the node's main() uses
    for n in (node, client, ref):
        ex.add_node(n)
    received: list[tuple[float, list[float]]] = []
    client.create_subscription(
        JointState,
        "/hexa/drive_setpoints",
        lambda m: received.append((time.monotonic(), list(m.position))),  # type: ignore[attr-defined]
        100,
    )
    goal_pub = client.create_publisher(PoseStamped, "/hexa/goal_pose", 10)

    def spin_for(s: float) -> None:
        end = time.monotonic() + s
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.001)

    def round_trips(cli: Any, req: Any, n: int) -> list[float]:
        while not cli.wait_for_service(timeout_sec=0.0):
            ex.spin_once(timeout_sec=0.01)
        out = []
        for _ in range(n):
            t0 = time.perf_counter()
            fut = cli.call_async(req)
            while not fut.done():
                ex.spin_once(timeout_sec=0.01)
            out.append(time.perf_counter() - t0)
        return out

    g = Geometry.default()
    try:
        spin_for(0.5)
        node.periods.clear()
        ticks.clear()
        missed0 = node.missed_ticks
        spin_for(seconds)
        stream_periods = list(node.periods)
        timer_periods = list(np.diff(ticks))
        res: dict[str, Any] = {
            "rate_hz": rate,
            "stream": _stats(stream_periods, rate),
            "stream_ticks_missed": node.missed_ticks - missed0,
            "timer": _stats(timer_periods, rate),
            "timer_ticks_missed": int(round(seconds * rate)) - len(ticks),
        }
        ik = client.create_client(SolveIK, "/hexa/solve_ik")
        trig = client.create_client(Trigger, "/bench/trigger")
        req = SolveIK.Request(pose=pose_to_msg(Pose.from_rpy(0.01, 0, 0.2, 0.05, 0, 0.1)))
        rt = round_trips(ik, req, calls)
        rt_ref = round_trips(trig, Trigger.Request(), calls)
        res["solve_ik_p50_us"] = _pct(rt, 50) * 1e6
        res["solve_ik_p99_us"] = _pct(rt, 99) * 1e6
        res["trigger_p50_us"] = _pct(rt_ref, 50) * 1e6
        res["trigger_p99_us"] = _pct(rt_ref, 99) * 1e6
        # goal -> first moving setpoint (several goals, alternating between two poses)
        latencies = []
        h = g.home_height
        for k in range(10):
            goal = Pose.from_rpy(0.005 * (1 if k % 2 else -1), 0.0, h)
            msg = PoseStamped()
            msg.header.frame_id = "hexa_base"
            msg.pose = pose_to_msg(goal)
            spin_for(0.05)
            held = received[-1][1]
            n0 = len(received)
            t0 = time.monotonic()
            goal_pub.publish(msg)
            while True:
                ex.spin_once(timeout_sec=0.001)
                new = [r for r in received[n0:] if r[1] != held]
                if new:
                    latencies.append(new[0][0] - t0)
                    break
                if time.monotonic() - t0 > 2.0:
                    break
            spin_for(0.6)
        res["goal_to_first_setpoint_client_p50_us"] = _pct(latencies, 50) * 1e6
        res["goal_to_first_setpoint_client_max_us"] = max(latencies) * 1e6 if latencies else -1
        inside = node.first_setpoint_latency[-10:]
        res["goal_to_first_setpoint_node_p50_us"] = _pct(inside, 50) * 1e6
        res["goal_to_first_setpoint_node_max_us"] = max(inside) * 1e6 if inside else -1
        res["goals_accepted"] = node.counts["accepted"]
        return res
    finally:
        node.shutdown()
        ex.shutdown()
        for n in (node, client, ref):
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench.ik_service", description=__doc__)
    ap.add_argument("--seconds", type=float, default=10.0, help="stream measurement per rate")
    ap.add_argument("--calls", type=int, default=500, help="service calls")
    ap.add_argument("--rates", default="500,1000")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    print_header("ik_service")
    from hexa_runtime.dds import use_loopback

    use_loopback()  # DDS on this machine only
    sys.setswitchinterval(REALTIME_SWITCH_INTERVAL)  # as the node's main() does
    rows = [run(float(r), args.seconds, args.calls) for r in args.rates.split(",")]
    for r in rows:
        s, t = r["stream"], r["timer"]
        print(f"--- {r['rate_hz']:.0f} Hz, {args.seconds:.0f} s")
        print(
            f"  setpoint stream (deadline thread): period error p50/p99/max "
            f"{s['error_p50_us']:.0f}/{s['error_p99_us']:.0f}/{s['error_max_us']:.0f} us, "
            f"> 2 periods {s['over_2x_percent']:.3f} %, ticks missed {r['stream_ticks_missed']}"
        )
        print(
            f"  plain rclpy timer (reference)   : period error p50/p99/max "
            f"{t['error_p50_us']:.0f}/{t['error_p99_us']:.0f}/{t['error_max_us']:.0f} us, "
            f"> 2 periods {t['over_2x_percent']:.3f} %, ticks missed {r['timer_ticks_missed']}"
        )
        print(
            f"  /hexa/solve_ik round trip p50/p99 {r['solve_ik_p50_us']:.0f}/"
            f"{r['solve_ik_p99_us']:.0f} us (std_srvs/Trigger reference "
            f"{r['trigger_p50_us']:.0f}/{r['trigger_p99_us']:.0f} us)"
        )
        print(
            f"  goal -> first setpoint: in the node p50 "
            f"{r['goal_to_first_setpoint_node_p50_us']:.0f} us "
            f"(max {r['goal_to_first_setpoint_node_max_us']:.0f}); at the client p50 "
            f"{r['goal_to_first_setpoint_client_p50_us']:.0f} us "
            f"(max {r['goal_to_first_setpoint_client_max_us']:.0f})"
        )
    if args.json:
        write_json(args.json, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
