"""Action goals benchmark: ``python -m bench.actions`` (a command, not a test).

The suite runs as ``make demo`` runs it (``hexa_bringup.all_in_one``: ik_service, controller,
hil_bridge, and the C target in its own process); this process is an ordinary action client over
DDS on localhost. Measured, in one run:

- CPU of the control process (% of one core) with the controller ENABLED and no goal: the
  reference;
- the same during back-to-back MoveToPose goals (±4 mm in z), and its ratio to the reference;
- how many goals ended REACHED, and their measured errors.

An action's execute callback awaits the goal's outcome. On rclpy 7.1.5's EventsExecutor a task
awaiting a Future makes the executor spin without sleeping, which took the GIL from the control
cycle (131 % of a core during goals, against 46 % idle; docs/performance.md): the ratio shows it.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from bench.common import print_header, write_json

GOAL_RATIO = 1.5  #: CPU during action goals over CPU enabled and idle, at most


def _cpu_seconds(pid: int) -> float:
    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def run(seconds: float, domain_id: int) -> dict[str, Any]:
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import SetBool

    from hexa_kinematics.geometry import Geometry
    from hexa_msgs_py.action import MoveToPose

    tmp = Path(tempfile.mkdtemp(prefix="bench_actions_"))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_LOG_DIR=str(tmp / "ros_log"))
    nodes = "ik_service,controller,hil_bridge,target_sim"
    channel = f"bench_actions_{os.getpid()}"
    cmd = [sys.executable, "-m", "hexa_bringup.all_in_one", "--channel", channel, "--nodes", nodes]
    log = tmp / "all_in_one.out"
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node("bench_actions", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)

    def until(pred: Any, what: str, timeout: float = 60.0) -> None:
        end = time.monotonic() + timeout
        while not pred():
            if proc.poll() is not None:
                raise RuntimeError(f"all_in_one exited:\n{log.read_text()[-2000:]}")
            if time.monotonic() > end:
                raise RuntimeError(f"timed out waiting for {what}")
            ex.spin_once(timeout_sec=0.005)

    def cpu_percent(s: float, work: Any = None) -> float:
        c0, t0 = _cpu_seconds(proc.pid), time.monotonic()
        if work is None:
            end = t0 + s
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
        else:
            work(t0 + s)
        return 100.0 * (_cpu_seconds(proc.pid) - c0) / (time.monotonic() - t0)

    g = Geometry.default()
    results: list[Any] = []

    def goals(end: float) -> None:
        k = 0
        while time.monotonic() < end:
            goal = MoveToPose.Goal()
            goal.target.header.frame_id = "hexa_base"
            goal.target.pose.position.z = g.home_height + (0.004 if k % 2 else -0.004)
            goal.target.pose.orientation.w = 1.0
            sent = action.send_goal_async(goal)
            until(sent.done, "the goal response")
            res = sent.result().get_result_async()
            until(res.done, "the goal result")
            results.append(res.result().result)
            k += 1

    try:
        until(lambda: "all_in_one: running" in log.read_text(), "the suite")
        enable = node.create_client(SetBool, "/hexa/controller/enable")
        until(lambda: enable.wait_for_service(timeout_sec=0.0), "the enable service")
        fut = enable.call_async(SetBool.Request(data=True))
        until(fut.done, "the enable answer")
        if not fut.result().success:
            raise RuntimeError(f"the controller was not enabled: {fut.result().message}")
        action = ActionClient(node, MoveToPose, "/hexa/move_to_pose")
        until(lambda: action.wait_for_server(timeout_sec=0.0), "the action server")
        cpu_percent(1.0)  # settle after enabling
        idle = cpu_percent(seconds)
        busy = cpu_percent(seconds, goals)
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        proc.terminate()
        try:
            proc.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    reached = [r for r in results if r.code == MoveToPose.Result.REACHED]
    return {
        "seconds": seconds,
        "cpu_enabled_idle_percent": idle,
        "cpu_action_goals_percent": busy,
        "ratio": busy / idle if idle > 0 else float("inf"),
        "goals": len(results),
        "reached": len(reached),
        "worst_position_error_mm": max((r.position_error for r in reached), default=-1) * 1e3,
        "worst_angle_error_deg": max((r.angle_error for r in reached), default=-1) * 57.29578,
        "not_reached": [r.message for r in results if r.code != MoveToPose.Result.REACHED],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench.actions", description=__doc__)
    ap.add_argument("--seconds", type=float, default=8.0, help="each of the two measurements")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    print_header("actions")
    from hexa_runtime.dds import use_loopback

    use_loopback()  # DDS on this machine only
    r = run(args.seconds, 20 + (os.getpid() + 31) % 80)
    idle, busy = r["cpu_enabled_idle_percent"], r["cpu_action_goals_percent"]
    print(
        f"  control process CPU, controller ENABLED, no goal : {idle:.0f} % of one core "
        "(reference)\n"
        f"  the same during back-to-back MoveToPose goals    : {busy:.0f} % "
        f"({r['ratio']:.2f}x the reference)\n"
        f"  goals: {r['goals']} in {args.seconds:g} s, {r['reached']} REACHED (worst measured "
        f"{r['worst_position_error_mm']:.4f} mm, {r['worst_angle_error_deg']:.4f} deg)"
    )
    for m in r["not_reached"][:5]:
        print(f"    not reached: {m}")
    checks = [
        (f"CPU during action goals / enabled idle <= {GOAL_RATIO}", r["ratio"] <= GOAL_RATIO),
        ("every goal REACHED", r["goals"] > 0 and r["reached"] == r["goals"]),
    ]
    print("goals:")
    for name, ok in checks:
        print(f"  [{'PASS' if ok else 'FAIL'}] {name}")
    if args.json:
        write_json(args.json, r)
    return 0 if all(ok for _, ok in checks) else 1


if __name__ == "__main__":
    sys.exit(main())
