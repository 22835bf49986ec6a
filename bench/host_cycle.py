"""``bench.host_cycle``: CPU per cycle of the real host cycle with the real nodes, per stage.

::

    python -m bench.host_cycle [--seconds 10] [--json PATH]

Runs the control process as ``make demo`` does (ik_service, controller and hil_bridge on one
host cycle, :class:`~hexa_runtime.host_cycle.HostCycle`), with target_sim as its own process on a
``hexa_ipc`` bus, enables the controller and keeps the drives moving on the demo's circle
trajectory. Every cycle records the host cycle thread's own CPU time (``thread_time_ns``) per
stage: read (CAN frames in, drive states published), setpoint (ik_service's stream), update
(the controller) and write (heartbeat and commands out). Beside it, in the same run, a reference:
a bare Python 500 Hz loop on the same deadline code, doing nothing, measured the same way (its
own cost per cycle: the wake-up and the bookkeeping). Printed: p50/p99 per stage and in all, the
share of the 2 ms period, the ratio to the reference, and the goal (issue "The HIL loop with
margin": host cycle <= 300 us p50 and <= 600 us p99 of CPU). It is a benchmark, not a test: the
figures depend on the machine, so the CPU model is printed with them.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import cpu_model, write_json
from hexa_runtime.deadline import run_at_rate

GOAL_P50_US = 300.0
GOAL_P99_US = 600.0
RATE_HZ = 500.0


def reference_loop(seconds: float) -> np.ndarray:
    """A bare 500 Hz loop's own CPU per cycle (µs): what any Python deadline loop costs here."""
    samples: list[int] = []
    stop = threading.Event()
    last = [0]

    def cycle(_now: float) -> None:
        t = time.thread_time_ns()
        if last[0]:
            samples.append(t - last[0])
        last[0] = t

    thread = threading.Thread(target=run_at_rate, args=(RATE_HZ, stop, cycle), daemon=True)
    thread.start()
    time.sleep(seconds)
    stop.set()
    thread.join(2.0)
    return np.asarray(samples, dtype=np.float64) / 1e3


def _stats(values: np.ndarray) -> dict[str, float]:
    if values.size == 0:
        return {"p50_us": float("nan"), "p99_us": float("nan"), "max_us": float("nan")}
    return {
        "p50_us": round(float(np.percentile(values, 50)), 1),
        "p99_us": round(float(np.percentile(values, 99)), 1),
        "max_us": round(float(values.max()), 1),
    }


def run(seconds: float) -> dict[str, Any]:
    from hexa_bringup.all_in_one import Suite
    from hexa_bringup.demo import DEMO_IK_OVERRIDES, make_driver
    from hexa_bringup.scenario import demo_scenario
    from hexa_hil_bridge.ipc_bus import register
    from hexa_runtime.host_cycle import STAGES

    register()
    channel = f"hexa_bench_{os.getpid()}"
    ref = reference_loop(min(3.0, seconds))
    steps = {s.phase: s for s in demo_scenario()}
    params: dict[str, dict[str, Any]] = {
        "ik_service": {**DEMO_IK_OVERRIDES, "platform_pose_rate": 50.0},
        "controller": {"feedback_max_age": 0.02, "feedback_stale_cycles": 15},
        "hil_bridge": {"silent_cycles": 25},
    }
    suite = Suite(  # target_sim: the C target as its own process, as in the demo
        ["ik_service", "controller", "hil_bridge", "target_sim"],
        interface="hexa_ipc",
        channel=channel,
        params=params,
    )
    profile: list[tuple[int, int, int, int]] = []
    notes: list[str] = []
    try:
        suite.start()
        driver = make_driver(list(steps.values()))
        suite.add_node(driver)
        spinner = threading.Thread(target=_spin, args=(suite,), daemon=True)
        spinner.start()
        _enable(driver, notes)
        suite.host_cycle.profile = profile
        end = time.monotonic() + seconds
        while time.monotonic() < end:  # keep the drives moving: the circle, again and again
            driver.publish_goal(steps["circle"])
            time.sleep(min(6.5, max(0.0, end - time.monotonic())))
        suite.host_cycle.profile = None
        overruns = suite.host_cycle.overruns
        state = driver.diag.get("hexa/controller", {}).get("state", "?")
    finally:
        suite.request_stop()
        suite.stop()
    arr = np.asarray(profile, dtype=np.float64) / 1e3  # µs, one row per cycle
    total = arr.sum(axis=1) if arr.size else np.zeros(0)
    result: dict[str, Any] = {
        "cpu_model": cpu_model(),
        "seconds": seconds,
        "cycles": int(arr.shape[0]) if arr.size else 0,
        "overruns": overruns,
        "controller_state_at_end": state,
        "notes": notes,
        "reference_loop": _stats(ref),
        "stages": {name: _stats(arr[:, i]) for i, name in enumerate(STAGES)} if arr.size else {},
        "host_cycle": _stats(total),
    }
    period_us = 1e6 / RATE_HZ
    hc = result["host_cycle"]
    hc["share_of_period_p50_percent"] = round(100.0 * hc["p50_us"] / period_us, 1)
    ref_p50 = max(result["reference_loop"]["p50_us"], 1e-3)
    hc["ratio_to_reference_p50"] = round(hc["p50_us"] / ref_p50, 1)
    return result


def _spin(suite: Any) -> None:
    suite.spin()


def _enable(driver: Any, notes: list[str]) -> None:
    from std_srvs.srv import SetBool, Trigger

    end = time.monotonic() + 15.0
    while driver.feedback < 10 or not driver.enable_client.service_is_ready():
        if time.monotonic() > end:
            raise RuntimeError("no drive feedback or no controller within 15 s")
        time.sleep(0.05)
    time.sleep(0.3)
    for attempt in range(5):
        state = driver.diag.get("hexa/controller", {}).get("state", "")
        if state in ("FAULT", "ESTOP"):
            _call(driver.reset_client, Trigger.Request())
            time.sleep(0.3)
        res = _call(driver.enable_client, SetBool.Request(data=True))
        for _ in range(20):
            time.sleep(0.1)
            if driver.diag.get("hexa/controller", {}).get("state") == "ENABLED":
                return
        notes.append(f"enable attempt {attempt + 1}: {res.message}")
    raise RuntimeError("the controller did not reach ENABLED: " + "; ".join(notes))


def _call(client: Any, request: Any) -> Any:
    fut = client.call_async(request)
    end = time.monotonic() + 5.0
    while not fut.done():
        if time.monotonic() > end:
            raise RuntimeError(f"no answer from {client.srv_name} within 5 s")
        time.sleep(0.01)
    return fut.result()


def print_result(r: dict[str, Any]) -> None:
    state = r["controller_state_at_end"]
    print(
        f"hexa host cycle benchmark ({r['cpu_model']}, {r['cycles']} cycles in {r['seconds']} s, "
        f"{r['overruns']} overruns, controller {state} at the end)"
    )
    print("  thread CPU per cycle       p50 µs    p99 µs    max µs")

    def row(name: str, s: dict[str, float]) -> None:
        print(f"  {name:24} {s['p50_us']:8.1f}  {s['p99_us']:8.1f}  {s['max_us']:8.1f}")

    row("reference (bare loop)", r["reference_loop"])
    for name, s in r["stages"].items():
        row(f"  {name}", s)
    hc = r["host_cycle"]
    row("host cycle (all stages)", hc)
    print(f"  share of the 2 ms period (p50): {hc['share_of_period_p50_percent']} %; "
          f"{hc['ratio_to_reference_p50']}x the bare loop")  # fmt: skip
    ok50, ok99 = hc["p50_us"] <= GOAL_P50_US, hc["p99_us"] <= GOAL_P99_US
    print("goals:")
    print(f"  [{'PASS' if ok50 else 'MISS'}] host cycle p50 {hc['p50_us']} µs "
          f"(goal <= {GOAL_P50_US:.0f})")  # fmt: skip
    print(f"  [{'PASS' if ok99 else 'MISS'}] host cycle p99 {hc['p99_us']} µs "
          f"(goal <= {GOAL_P99_US:.0f})")  # fmt: skip
    for n in r["notes"]:
        print(f"  note: {n}")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench.host_cycle", description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="measured time (default 10 s)")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    a = ap.parse_args(argv)
    if not 1.0 <= a.seconds <= 600.0:
        print("bench.host_cycle: --seconds must be in 1..600", file=sys.stderr)
        return 2
    from hexa_runtime.dds import use_loopback

    use_loopback()  # DDS on this machine only
    r = run(a.seconds)
    print_result(r)
    if a.json is not None:
        write_json(a.json, r)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
