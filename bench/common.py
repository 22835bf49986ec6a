"""What every benchmark shares: the machine it ran on, best-of timing, its own subprocesses."""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]  #: the repository root (bench/ is at its top)


def cpu_model() -> str:
    """The CPU model from /proc/cpuinfo ("unknown" where there is none)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> str:
    """One line for a benchmark's header: CPU model, CPUs, Python."""
    return f"{cpu_model()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"


def print_header(name: str) -> None:
    """Every benchmark prints what it ran on first (the figures depend on it)."""
    print(f"{name} benchmark on {machine()}", flush=True)


def best_of(fn: Callable[[], Any], repeat: int) -> float:
    """The shortest of ``repeat`` wall-clock runs of ``fn`` (s)."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def module_cmd(name: str) -> list[str]:
    """The command that runs benchmark module ``bench.<name>`` in a new interpreter."""
    return [sys.executable, "-m", f"bench.{name}"]


def subprocess_env(env: dict[str, str] | None = None) -> dict[str, str]:
    """``env`` (default: this process's) with the repository on PYTHONPATH, so that a child
    started with :func:`module_cmd` finds ``bench`` from any working directory."""
    out = dict(os.environ if env is None else env)
    out["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), out.get("PYTHONPATH", "")) if p)
    return out


def write_json(path: Path, data: Any) -> None:
    """A benchmark's results as JSON (``--json PATH``), its folder made if needed."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, default=str))
