"""A simulated target started by TargetProcess stops when its owner is gone.

The target runs in a session of its own (a Ctrl-C reaches its owner only). An owner killed with
SIGKILL (a test run stopped hard, a runner that crashed) used to leave it running at SCHED_FIFO
for good, taking CPU from everything after it; with ``--exit-with-parent`` it notices within
about half a second and stops as on SIGTERM.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

OWNER = """
import subprocess, sys, time
from hexa_hil_bridge.target_process import TargetProcess
t = TargetProcess("hexa_ipc", sys.argv[1], priority=0, stdout=subprocess.DEVNULL)
print(t.pid, flush=True)
time.sleep(60)
"""


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_the_target_stops_when_its_owner_is_killed() -> None:
    owner = subprocess.Popen(
        [sys.executable, "-c", OWNER, f"hexa_orphan_{os.getpid()}"],
        stdout=subprocess.PIPE,
        text=True,
    )
    target = 0
    try:
        line = owner.stdout.readline() if owner.stdout else ""
        assert line.strip().isdigit(), f"the owner did not start a target: {line!r}"
        target = int(line)
        time.sleep(0.5)
        assert _alive(target), "the target is not running"
        owner.kill()
        owner.wait()
        end = time.monotonic() + 5.0
        while _alive(target) and time.monotonic() < end:
            time.sleep(0.05)
        assert not _alive(target), "the target outlived its owner by 5 s"
    finally:
        if owner.poll() is None:
            owner.kill()
            owner.wait()
        if target and _alive(target):
            os.kill(target, signal.SIGKILL)
