"""gc_policy.quiet_gc in a fresh interpreter (it changes process-wide collector settings)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from hexa_runtime.gc_policy import quiet_gc

PROBE = r"""
import gc, time
from hexa_runtime.gc_policy import GEN2_THRESHOLD, gc_stats, quiet_gc
t = quiet_gc(period=0.05)
assert quiet_gc(period=0.05) is t, "idempotent"
assert gc.get_threshold()[2] == GEN2_THRESHOLD
before = gc.get_freeze_count()
gen2 = gc_stats()["gc_collections_gen2"]
keep = [[i] for i in range(200_000)]  # long-lived containers: what used to reach generation 2
time.sleep(0.3)
after = gc.get_freeze_count()
assert after >= before + 150_000, (before, after)  # the survivors were frozen by the thread
assert gc_stats()["gc_collections_gen2"] == gen2, "no automatic full collection"
cycle = []; cycle.append(cycle); del cycle  # a young cycle is still freed by generation 0/1
print("ok", before, after)
"""


def test_quiet_gc_freezes_survivors_and_stops_full_collections() -> None:
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.startswith("ok")


@pytest.mark.parametrize("period", [0.0, -1.0, "1"])
def test_quiet_gc_rejects_a_bad_period(period: object) -> None:
    with pytest.raises(ValueError, match="period"):
        quiet_gc(period)  # type: ignore[arg-type]
