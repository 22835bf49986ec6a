"""bench.host_cycle runs the real control process against target_sim and reports every stage.

Only that it measures what it says (cycles profiled, four stages, the reference loop, the goal
lines); the figures themselves are the benchmark's business, not a test's (they depend on the
machine: docs/performance.md), and so is whether its strict supervision (stale after 20 ms)
kept the controller ENABLED on this machine: the state it ended in is reported, not required.
One second is enough to profile some hundred cycles.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # the benchmarks are not a package of the build: bench/ at the top


def test_the_benchmark_profiles_every_stage_of_the_host_cycle(tmp_path: Path) -> None:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, (str(REPO), env.get("PYTHONPATH"))))
    env.update(
        ROS_DOMAIN_ID=str(30 + os.getpid() % 60),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_LOG_DIR=str(tmp_path / "roslog"),
        XDG_RUNTIME_DIR=str(tmp_path),
    )
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [sys.executable, "-m", "bench.host_cycle", "--seconds", "1",
         "--json", str(out)],
        capture_output=True, text=True, timeout=120, env=env,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    r = json.loads(out.read_text())
    assert r["cycles"] > 0 and r["controller_state_at_end"] in ("ENABLED", "FAULT"), r
    assert list(r["stages"]) == ["read", "setpoint", "update", "write"]
    total = r["host_cycle"]["p50_us"]
    assert 0 < r["reference_loop"]["p50_us"] and all(
        0 < s["p50_us"] <= total for s in r["stages"].values()
    ), r
    for text in ("reference (bare loop)", "host cycle (all stages)", "host cycle p50"):
        assert text in proc.stdout
    assert r["cpu_model"] in proc.stdout


def test_a_bad_duration_is_refused() -> None:
    from bench.host_cycle import main

    assert main(["--seconds", "0"]) == 2
