"""The simulated target as a process of its own on a bus that reaches other processes (ROS-free).

A real board is its own computer; so is the simulated one here: ``python -m
hexa_hil_bridge.target_sim`` (the C firmware's executable, which replaces the Python launcher and
keeps its pid) on ``hexa_ipc`` or SocketCAN. :class:`TargetProcess` starts it, waits until it can
hear the host, and stops it with SIGTERM (the target's clean stop: it prints its one-line summary,
``hexa_target: ... frames sent N, ...``, to the stdout it was given).
"""

from __future__ import annotations

import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

from .errors import HilBridgeError
from .ipc_bus import INTERFACE as IPC_INTERFACE
from .ipc_bus import channel_dir
from .target_sim import REALTIME_PRIORITY


class TargetProcessError(HilBridgeError, RuntimeError):
    """The target process exited, or did not come up in time."""


class TargetProcess:
    """``target_sim`` in a process (and session) of its own; :meth:`stop` ends it.

    ``command_timeout`` and ``heartbeat_timeout`` relax the firmware's watchdogs (s), e.g. for
    tests on shared cores; ``extra_args`` are more ``target_sim`` options (fault injection,
    ``--stats-file``).
    On ``hexa_ipc`` the constructor returns once the target listens on the channel: a host that
    sent before would reach the other peers only until its next peer refresh (0.2 s), as a host
    that talks before the board is powered.
    """

    def __init__(
        self,
        interface: str,
        channel: str,
        *,
        priority: int = REALTIME_PRIORITY,
        command_timeout: float | None = None,
        heartbeat_timeout: float | None = None,
        extra_args: Sequence[str] = (),
        stdout: IO[Any] | None = None,
        start_timeout: float = 10.0,
    ) -> None:
        self.interface, self.channel = interface, channel
        # --exit-with-parent: it stops when its owner is gone (a SIGKILLed test or runner)
        cmd = [sys.executable, "-m", "hexa_hil_bridge.target_sim", "--interface", interface,
               "--channel", channel, "--realtime-priority", str(priority),
               "--exit-with-parent"]  # fmt: skip
        self._dir: tempfile.TemporaryDirectory[str] | None = None
        firmware = {
            name: float(value)
            for name, value in (
                ("command_timeout", command_timeout), ("heartbeat_timeout", heartbeat_timeout)
            )
            if value is not None
        }  # fmt: skip
        if firmware:
            # the package's target_sim.yaml with these firmware values (the rest unchanged)
            import yaml

            from .target_config import default_config_path

            data = yaml.safe_load(default_config_path().read_text(encoding="utf-8"))
            data.setdefault("firmware", {}).update(firmware)
            self._dir = tempfile.TemporaryDirectory(prefix="hexa_target_")
            config = Path(self._dir.name) / "target_sim.yaml"
            config.write_text(yaml.safe_dump(data, sort_keys=False))
            cmd += ["--config", str(config)]
        # A session of its own: a Ctrl-C reaches the caller only, which can send the host's
        # DISABLE before it stops the target.
        self.proc: subprocess.Popen[bytes] | None = subprocess.Popen(
            [*cmd, *extra_args], start_new_session=True, stdout=stdout
        )
        self.pid = self.proc.pid
        if interface == IPC_INTERFACE:
            try:
                self._wait_for_socket(start_timeout)
            except TargetProcessError:
                self.stop()
                raise

    def _wait_for_socket(self, timeout: float) -> None:
        proc = self.proc
        assert proc is not None
        directory = channel_dir(self.channel)
        end = time.monotonic() + timeout
        while proc.poll() is None and time.monotonic() < end:
            if any(directory.glob(f"{proc.pid}-*.sock")):
                return
            time.sleep(0.005)
        self.check()
        raise TargetProcessError(
            f"target_sim did not open a socket in {directory} within {timeout:g} s"
        )

    def check(self) -> None:
        """TargetProcessError if the process has exited (e.g. on a bad configuration)."""
        if self.proc is not None and self.proc.poll() is not None:
            raise TargetProcessError(
                f"target_sim exited with status {self.proc.returncode} (its output above)"
            )

    @property
    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self, timeout: float = 5.0) -> int | None:
        """SIGTERM, then SIGKILL after ``timeout``; the exit status (None if already stopped)."""
        proc, self.proc = self.proc, None
        if proc is None:
            return None
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        else:
            print(f"target_sim had exited with status {proc.returncode}", file=sys.stderr)
        if self._dir is not None:
            self._dir.cleanup()
            self._dir = None
        return proc.returncode
