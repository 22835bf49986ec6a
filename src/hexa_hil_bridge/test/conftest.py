"""Shared by hexa_hil_bridge's tests."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import pytest

from hexa_hil_bridge import protocol as p


def _forty_cycles(runner: Any, core: Any, sim: Any, *buses: Any) -> None:
    """Start ``runner`` without threads, enable, and run 40 lockstep cycles with commands
    against ``sim`` (read, command, write, 2 ms apart); then stop it and shut the buses."""
    runner.start(threads=False)
    try:
        t = time.monotonic()
        core.request_mode(p.Mode.ENABLE)
        for k in range(40):
            sim.step()
            time.sleep(0.002)
            runner.read()
            core.set_command([0.1 * (k % 3)] * 6, time.monotonic())
            runner.write(t + 0.002 * k)
    finally:
        runner.stop()
        for bus in buses:
            bus.shutdown()


@pytest.fixture
def forty_cycles() -> Callable[..., None]:
    return _forty_cycles
