"""Helpers for system tests that start processes: stop one by its PID, gracefully first."""

import os
import signal
import subprocess


def stop(proc: subprocess.Popen, timeout: float = 10.0) -> None:
    """SIGINT (rclpy cleans up its shared-memory segments), then SIGKILL if it hangs."""
    if proc.poll() is not None:
        return
    os.kill(proc.pid, signal.SIGINT)
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=timeout)
