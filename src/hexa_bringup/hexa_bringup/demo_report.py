"""How the demo's processes kept their cycles, and the printed summary."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from hexa_hil_bridge.bridge_runner import READ_MAX_FRAMES


def host_cycle_stats(cycle: Any, runner: Any, before_scenario: int = 0) -> dict[str, Any] | None:
    """The host cycle's own counters and the bridge's read backlog (None with --separate-loops);
    ``before_scenario``: the backlog drops counted when the scenario started (start-up)."""
    if cycle is None:
        return None
    dropped = runner.rx_backlog_dropped if runner is not None else 0
    return {
        "scheduling": cycle.scheduling,
        "cycles": cycle.cycles,
        "overruns": cycle.overruns,
        "read_errors": cycle.read_errors,
        "write_errors": cycle.write_errors,
        "rx_backlog_dropped": dropped,
        "rx_backlog_dropped_in_scenario": dropped - before_scenario,
        "rx_backlog_max": runner.rx_backlog_max if runner is not None else 0,
        "late_states_skipped": runner.late_states_skipped if runner is not None else 0,
    }


class ProcessCpu:
    """CPU time of this process and of the demo's child processes over the scenario (Linux)."""

    def __init__(self) -> None:
        self.pids: dict[str, int] = {}
        self._t0 = 0.0
        self._start: dict[str, float] = {}

    def add(self, name: str, pid: int) -> None:
        self.pids[name] = pid

    def _sample(self) -> dict[str, float]:
        out = {"control process": time.process_time()}
        tick = os.sysconf("SC_CLK_TCK")
        for name, pid in self.pids.items():
            try:
                fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            out[name] = (int(fields[11]) + int(fields[12])) / tick  # utime + stime
        return out

    def start(self) -> None:
        self._t0, self._start = time.monotonic(), self._sample()

    def stop(self) -> dict[str, float]:
        """Per process: percent of one core over the time since :meth:`start`."""
        wall = max(time.monotonic() - self._t0, 1e-6)
        end = self._sample()
        return {
            k: round(100.0 * (end[k] - self._start[k]) / wall, 1) for k in end if k in self._start
        }


def keeping_up(k: dict[str, Any]) -> list[str]:
    """How each process kept its cycle, in words: what a reader needs to tell a machine that
    could not keep up from a controller that tracks badly."""
    words: list[str] = []
    hc = k.get("host_cycle")
    if hc:
        cycles = max(int(hc["cycles"]), 1)
        share = 100.0 * hc["overruns"] / cycles
        verdict = "kept up" if share < 1.0 else "did NOT keep up"
        words.append(
            f"host cycle {verdict}: {hc['overruns']} of {cycles} cycles overran ({share:.2f} %)"
            + (
                f"; {hc['rx_backlog_dropped']} received frames dropped from read backlogs "
                f"({hc.get('rx_backlog_dropped_in_scenario', '?')} of them during the scenario) "
                f"(largest {hc['rx_backlog_max']} waiting; at most {READ_MAX_FRAMES} are decoded "
                "per cycle)"
                if hc["rx_backlog_dropped"]
                else ""
            )
        )
    tg = k.get("target_sim")
    if tg:
        where = "its own process" if tg.get("process") else "the control process"
        if tg.get("impl"):
            where = f"{tg['impl']}, {where}"
        cycles = max(int(tg["cycles"]), 1)
        slow = tg["missed"] > 0.01 * cycles or tg["lateness_p99_ms"] > 2.0
        verdict = "did NOT keep its cycle" if slow else "kept its cycle"
        lost = tg.get("bus_dropped")
        words.append(
            f"target ({where}) {verdict}: lateness p99 {tg['lateness_p99_ms']} ms, max "
            f"{tg['lateness_max_ms']} ms, {tg['missed']} cycles skipped, {tg['caught_up']} "
            "caught up"
            + (
                f", {lost} frames found a peer's queue full (the host's or the tap's)"
                if lost
                else ""
            )
        )
    if tg and "state" in tg and "faults" in tg:
        clean = tg["state"] == "IDLE" and not tg["faults"]
        words.append(
            f"target left in state {tg['state']}, faults 0x{int(tg['faults']):04x}: "
            + ("an orderly stop (drives disabled, then the heartbeats stopped)" if clean
               else "NOT an orderly stop")
        )  # fmt: skip
    cpu = k.get("cpu_percent") or {}
    if cpu:
        words.append(
            "CPU (% of one core): " + ", ".join(f"{name} {v:.0f}" for name, v in cpu.items())
        )
    return words


def target_stats(sim: Any) -> dict[str, Any] | None:
    """How the in-process simulated target kept its cycle (None when it runs elsewhere)."""
    return None if sim is None else sim.stats_dict()


def loop_periods(periods: Any, rate: float, missed: int) -> dict[str, Any]:
    """Statistics of a node's loop periods (s; a list, or a ring buffer with ``recent()``)."""
    values = periods.recent() if hasattr(periods, "recent") else periods
    p = np.asarray(values, dtype=np.float64) * 1e6
    nominal = 1e6 / rate
    if p.size == 0:
        return {"nominal_us": nominal, "p50_us": -1, "p99_us": -1, "max_us": -1, "missed": missed}
    err = np.abs(p - nominal)
    return {
        "nominal_us": nominal,
        "p50_us": round(float(np.percentile(p, 50)), 1),
        "p99_us": round(float(np.percentile(p, 99)), 1),
        "max_us": round(float(p.max()), 1),
        "error_p99_us": round(float(np.percentile(err, 99)), 1),
        "over_two_periods": int((p > 2 * nominal).sum()),
        "missed_or_overruns": int(missed),
        "cycles": int(p.size + 1),
        "samples_us": [round(float(v), 1) for v in p],
    }


def print_summary(s: dict[str, Any]) -> None:
    from hexa_hil_bridge.bridge_core import JOINT_NAMES

    print("\n=== hexa demo summary ===")
    pay = s.get("payload")
    if pay:
        print(f"payload: {pay['mass_kg']:g} kg at {tuple(pay['com_m'])} m (hexa_platform) on the "
              f"simulated platform and in ik_service; effort feedforward on")
    for p in [*s["phases"], *s.get("actions", [])]:
        print(f"  {p['phase']:7} {p.get('result', '?'):9} {p.get('status_text', '')[:90]}")
        if p.get("end_text"):
            print(f"  {'':7} {'':9} {p['end_text'][:110]}")
    if "tracking" in s:
        tr = s["tracking"]
        print(f"tracking error per drive ({tr['samples']} feedback samples), commanded - measured:")
        for name, r, m in zip(JOINT_NAMES, tr["rms_mrad"], tr["max_mrad"], strict=True):
            print(f"  {name}: RMS {r:.4f} mrad, max {m:.4f} mrad")
        pe = s["pose_error"]
        print(
            f"platform pose error: position RMS {pe['position_rms_mm']:.4f} mm "
            f"(max {pe['position_max_mm']:.4f}), orientation RMS {pe['angle_rms_deg']:.5f}° "
            f"(max {pe['angle_max_deg']:.5f}°)"
        )
    st = s.get("steady_torque")
    if st:
        print(f"steady-state torque at rest at home (N·m; {st['samples']} samples): applied in "
              f"the simulation vs predicted by the inverse dynamics (dry friction may hold up to "
              f"0.08 of it)")
        sp = st.get("setpoint_effort_nm") or [float("nan")] * 6
        rows = zip(JOINT_NAMES, st["measured_nm"], st["predicted_nm"], st["reported_nm"], sp,
                   strict=True)  # fmt: skip
        for name, m, p, r, e in rows:
            print(f"  {name}: applied {m:+.4f}, predicted {p:+.4f} (difference {m - p:+.4f}); "
                  f"target's report {r:+.1f}, setpoint effort {e:+.4f}")
    for name, d in s["loop"].items():
        print(
            f"loop {name}: period p50 {d['p50_us']} µs, p99 {d['p99_us']} µs, max {d['max_us']} µs"
            f" (nominal {d['nominal_us']:.0f}); > 2 periods: {d.get('over_two_periods', '?')}, "
            f"missed/overruns: {d['missed_or_overruns']}"
        )
    for line in s.get("keeping_up", []):
        print(line)
    c = s["can"]
    print(
        f"CAN frames: sent {c['tx_frames']}, received {c['rx_frames']} "
        f"(feedback {c['rx_feedback']}, malformed {c['rx_malformed']})"
    )
    print(f"rejected goal: {s['rejected_goal_reason']}")
    for reason in s.get("controller_left_enabled", []):
        print(f"controller left ENABLED: {reason}")
    if "within_bounds" in s:
        print(
            "bounds: "
            + ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in s["within_bounds"].items())
        )
    for name, b in s.get("bag", {}).items():
        total = sum(b["messages"].values())
        print(
            f"bag {name}: {total} messages on {len(b['messages'])} topics, "
            f"{b['bytes'] / 1e6:.1f} MB"
        )
    for e in s["errors"]:
        print(f"ERROR: {e}")
    print("result:", "OK" if s.get("ok") else "FAILED")
