"""Part 3 of bench.recorder: the recorder's extra CPU in the running suite."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from bench.common import REPO, module_cmd
from hexa_runtime.ros_main import stop_process as stop

from .procs import (
    all_cpu_seconds,
    bag_messages,
    cpu_seconds,
    others_cpu_seconds,
    recorder_cmd,
    ros_env,
    start,
    wait_for,
)
from .report import fmt, spread

#: the topics of the suite the recorder finds in the graph (without publish_can_frames)
SUITE_TOPICS = 8

# Part 3: CPU cost in the running suite
# --------------------------------------------------------------------------------------------


def find_helper(explicit: Path | None) -> Path:
    if explicit is not None:
        return explicit
    helper = REPO / "test" / "helpers" / "bridge_with_sim.py"
    if helper.is_file():
        return helper
    raise SystemExit(f"bench.recorder: {helper} not found: give --helper")


def suite_cmds(helper: Path, seconds: float, bridge_record: Path | None) -> dict[str, list[str]]:
    # The supervision is relaxed for 2 shared cores (as bridge_with_sim relaxes the target's
    # watchdog), so that a scheduling hiccup does not end the run with a fault.
    ros = ["-p", "silent_cycles:=50"]
    if bridge_record is not None:
        ros += ["-p", "record:=true", "-p", f"record_path:={bridge_record}"]
    launch = [*module_cmd("recorder.bridge_launch"), str(helper), *ros, "--"]
    bridge = [*launch, "--max-seconds", str(seconds + 120), "--channel", f"bench_rec_{os.getpid()}"]
    return {
        "bridge+target_sim": bridge,
        "controller": [
            *(sys.executable, "-m", "hexa_controller.controller_node", "--ros-args"),
            *("-p", "feedback_max_age:=0.05", "-p", "feedback_stale_cycles:=25"),
        ],
        "ik_service": [sys.executable, "-m", "hexa_kinematics.ik_service_node"],
    }


def _read(log: Path) -> str:
    return log.read_text(errors="replace") if log.exists() else ""


def suite_run(
    config: str,
    helper: Path,
    seconds: float,
    warmup: float,
    domain_id: int,
    d: Path,
    enable: bool = True,
) -> dict[str, Any]:
    d.mkdir()
    env = ros_env(domain_id, d / "ros_log")
    bridge_bag = d / "can_bag" if config == "recorder + bridge CAN recording" else None
    procs: dict[str, subprocess.Popen[Any]] = {}
    logs: dict[str, Path] = {}
    try:
        for name, cmd in suite_cmds(helper, seconds + warmup, bridge_bag).items():
            logs[name] = d / f"{name}.out"
            procs[name] = start(cmd, env, logs[name])
        if config != "suite alone":
            logs["recorder"] = d / "recorder.out"
            procs["recorder"] = start(recorder_cmd(d / "bag"), env, logs["recorder"])
        wait_for(lambda: "ready" in _read(logs["bridge+target_sim"]), "the bridge", 60, procs)
        if "recorder" in procs:
            wait_for(
                lambda: _read(logs["recorder"]).count("recording /") >= SUITE_TOPICS,
                f"the recorder to subscribe {SUITE_TOPICS} topics",
                60,
                procs,
            )
        if enable:
            time.sleep(1.0)  # the controller has discovered the bridge's services
            logs["enabler"] = d / "enabler.out"
            procs["enabler"] = start(module_cmd("recorder.enabler"), env, logs["enabler"])
            wait_for(lambda: "enabled" in _read(logs["enabler"]), "enabling", 60, procs)
            if "not enabled" in _read(logs["enabler"]):  # reported; the run goes on
                print(f"  {_read(logs['enabler']).strip()}", flush=True)
        time.sleep(warmup)
        load0 = os.getloadavg()[0]
        cpu0 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
        all0, t0, t0_ns = all_cpu_seconds(), time.monotonic(), time.time_ns()
        time.sleep(seconds)
        cpu1 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
        all1, wall, t1_ns = all_cpu_seconds(), time.monotonic() - t0, time.time_ns()
        load1 = os.getloadavg()[0]
        for name, p in procs.items():
            if p.poll() is not None:
                raise RuntimeError(f"{name} exited during the run: {_read(logs[name])[-2000:]}")
    finally:
        for p in procs.values():
            stop(p)
    cpu = {n: 100.0 * (cpu1[n] - cpu0[n]) / wall for n in procs}
    mine = {os.getpid(), *(p.pid for p in procs.values())}
    suite = sum(v for n, v in cpu.items() if n not in ("recorder", "enabler"))
    row: dict[str, Any] = {
        "config": config,
        "cpu_percent": cpu,
        "suite_cpu_percent": suite,
        "total_cpu_percent": suite + cpu.get("recorder", 0.0),
        "others_cpu_percent": 100.0 * others_cpu_seconds(all0, all1, mine) / wall,
        "load1_start": load0,
        "load1_end": load1,
    }
    if enable:
        tail = _read(logs["enabler"]).strip().splitlines()[-1]
        row["enabler"] = json.loads(tail) if tail.startswith("{") else tail
        last = row["enabler"].get("last", {}) if isinstance(row["enabler"], dict) else {}
        row["enabled_throughout"] = isinstance(row["enabler"], dict) and all(
            set(states) == {"ENABLED"} for states in row["enabler"]["states_in_window"].values()
        )
        ctrl = row["enabler"]["states_in_window"]["hexa/controller"] if isinstance(
            row["enabler"], dict) else {}  # fmt: skip
        row["enabled_share"] = ctrl.get("ENABLED", 0) / max(1, sum(ctrl.values()))
        row["enabled_at_end"] = all(v == "ENABLED" for v in last.values()) and bool(last)
    if "recorder" in procs:
        window = [t for _t, t in bag_messages(d / "bag") if t0_ns <= t <= t1_ns]
        row["recorded_per_s"] = len(window) / ((t1_ns - t0_ns) * 1e-9)
    if bridge_bag is not None:
        window = [t for _t, t in bag_messages(bridge_bag) if t0_ns <= t <= t1_ns]
        row["can_recorded_per_s"] = len(window) / ((t1_ns - t0_ns) * 1e-9)
    return row


SUITE_CONFIGS = ["suite alone", "with recorder", "recorder + bridge CAN recording"]


def bench_suite(
    helper: Path,
    seconds: float,
    warmup: float,
    repeats: int,
    domain_id: int,
    tmp: Path,
    enable: bool = True,
) -> dict[str, Any]:
    print(f"\n== CPU in the running suite: {seconds:g} s windows after {warmup:g} s warm-up, "
          f"{repeats} repeats (configurations interleaved), % of one core, "
          "median [min-max]")  # fmt: skip
    runs: dict[str, list[dict[str, Any]]] = {c: [] for c in SUITE_CONFIGS}
    for r in range(repeats):
        for k, config in enumerate(SUITE_CONFIGS):
            d = tmp / f"suite_{r}_{k}"
            row = suite_run(config, helper, seconds, warmup, domain_id, d, enable)
            runs[config].append(row)
            held = (
                f", controller ENABLED in {100 * row['enabled_share']:.0f} % of the diagnostics"
                if enable else ""
            )  # fmt: skip
            print(f"  run {r + 1}/{repeats} {config}: total {row['total_cpu_percent']:.1f} %"
                  f" (others on the machine {row['others_cpu_percent']:.1f} %,"
                  f" load {row['load1_start']:.2f}{held})", flush=True)  # fmt: skip
    names = ["bridge+target_sim", "controller", "ik_service", "recorder"]
    print(f"{'configuration':32s} " + " ".join(f"{n:>19s}" for n in names)
          + f" {'suite':>19s} {'total':>19s} {'others':>19s} {'recorded msgs/s':>22s}")  # fmt: skip
    summary: dict[str, Any] = {}
    for config, rows in runs.items():
        s: dict[str, Any] = {}
        for n in names:
            vals = [x["cpu_percent"][n] for x in rows if n in x["cpu_percent"]]
            if vals:
                s[n] = spread(vals)
        for key in ("suite_cpu_percent", "total_cpu_percent", "others_cpu_percent",
                    "recorded_per_s", "can_recorded_per_s", "load1_start",
                    "enabled_share"):  # fmt: skip
            vals = [x[key] for x in rows if key in x]
            if vals:
                s[key] = spread(vals)
        summary[config] = s
        cells = " ".join(f"{fmt(s[n], digits=1) if n in s else '-':>19s}" for n in names)
        rec = fmt(s["recorded_per_s"]) if "recorded_per_s" in s else "-"
        if "can_recorded_per_s" in s:
            rec += f" + CAN {s['can_recorded_per_s']['median']:,.0f}"
        print(
            f"{config:32s} {cells} {fmt(s['suite_cpu_percent'], digits=1):>19s}"
            f" {fmt(s['total_cpu_percent'], digits=1):>19s}"
            f" {fmt(s['others_cpu_percent'], digits=1):>19s} {rec:>22s}"
        )
    base = [x["total_cpu_percent"] for x in runs["suite alone"]]
    for config in SUITE_CONFIGS[1:]:
        extra = [
            x["total_cpu_percent"] - b for x, b in zip(runs[config], base, strict=True)
        ]  # paired by repeat: the runs of one repeat are back to back
        summary[config]["extra_cpu_percent"] = spread(extra)
        print(f"extra CPU, {config}: {fmt(spread(extra), digits=1)} % of one core"
              " (total minus the suite alone of the same repeat)")  # fmt: skip
    return {"summary": summary, "runs": runs}
