"""bench.recorder's processes: ROS environment, start and stop, CPU from /proc, bags."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

CLK_TCK = os.sysconf("SC_CLK_TCK")


def ros_env(domain_id: int, log_dir: Path) -> dict[str, str]:
    from hexa_runtime.dds import use_loopback

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_LOG_DIR=str(log_dir))
    use_loopback(env)  # DDS on this machine only
    return env


def start(cmd: list[str], env: dict[str, str], log: Path) -> subprocess.Popen[Any]:
    with open(log, "wb") as out:
        return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env)


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process (all its threads), in seconds."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # fields 14 and 15 of stat(5)


def all_cpu_seconds() -> dict[int, float]:
    """utime + stime of every process, in seconds (not cutime: a child reaped in the window
    would add its whole life). Per-process times are exact; /proc/stat samples at the timer tick
    and under-counts the suite's 500 Hz loops (they sleep across the ticks)."""
    out: dict[int, float] = {}
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:  # gone meanwhile
            continue
        out[int(entry.name)] = (int(fields[11]) + int(fields[12])) / CLK_TCK
    return out


def others_cpu_seconds(before: dict[int, float], after: dict[int, float], ours: set[int]) -> float:
    """CPU time of every other process between two :func:`all_cpu_seconds` snapshots: a lower
    bound (a process that started in between counts whole, one that ended in between not)."""
    return sum(t - before.get(pid, 0.0) for pid, t in after.items() if pid not in ours)


def wait_for(pred: Callable[[], bool], what: str, timeout: float, procs: dict[str, Any]) -> None:
    end = time.monotonic() + timeout
    while not pred():
        for name, p in procs.items():
            if p.poll() is not None:
                raise RuntimeError(f"{name} exited with {p.returncode} while waiting for {what}")
        if time.monotonic() > end:
            raise RuntimeError(f"timed out waiting for {what}")
        time.sleep(0.05)


def bag_messages(directory: Path) -> list[tuple[str, int]]:
    """(topic, log_time) of every message of every .mcap file under ``directory``."""
    from mcap.reader import make_reader

    out: list[tuple[str, int]] = []
    for path in sorted(directory.glob("*.mcap")):
        with open(path, "rb") as f:
            for _s, ch, m in make_reader(f).iter_messages(log_time_order=False):
                out.append((ch.topic, m.log_time))
    return out


def recorder_cmd(path: Path, topics: list[str] | None = None) -> list[str]:
    cmd = [sys.executable, "-m", "hexa_recording.recorder_node", "--ros-args",
           "-p", f"path:={path}", "-p", "stem:=bench"]  # fmt: skip
    if topics:
        cmd += ["-p", "topics:=[" + ", ".join(f"'{t}'" for t in topics) + "]"]
    return cmd
