"""How every hexa node runs its process (shared by the nodes of all hexa packages).

- ``sys.setswitchinterval(0.0002)``: the GIL is handed over every 5 ms by default, so a real-time
  thread waking at its deadline would wait that long while the executor thread runs Python code.
- ``EventsExecutor.spin_once`` in a loop: far less Python per event than SingleThreadedExecutor,
  so the deadline threads get the GIL on time (docs/architecture.md §3: its ``spin()`` is broken
  here, its ``spin_once`` works; MultiThreadedExecutor stalls).
- Jazzy's try/finally shutdown; Ctrl-C and SIGTERM end the loop cleanly: our own handlers
  (not rclpy's, which invalidates the context at once, while the nodes' deadline threads still
  publish and log "publisher's context is invalid") end the spin loop, ``stop(node)`` stops
  those threads, and only then is the context shut down. A second signal interrupts the
  shutdown itself (KeyboardInterrupt).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from collections.abc import Callable
from typing import Any

REALTIME_SWITCH_INTERVAL = 0.0002  #: s


def start_side_executor(executor: Any, stop: Any, context: Any, name: str) -> threading.Thread:
    """A started daemon thread ``name`` that spins a node's second executor until ``stop`` (a
    threading.Event) is set or ``context`` shuts down; an exception after either ends it
    quietly."""

    def spin() -> None:
        while not stop.is_set() and context.ok():
            try:
                executor.spin_once(timeout_sec=0.1)
            except Exception:  # noqa: BLE001 - shutdown (context invalid) ends the thread
                if not stop.is_set() and context.ok():
                    raise
                return

    thread = threading.Thread(target=spin, name=name, daemon=True)
    thread.start()
    return thread


def run_node(
    make_node: Callable[[], Any],
    args: list[str] | None = None,
    *,
    name: str,
    config_errors: tuple[type[BaseException], ...] = (ValueError, TypeError),
    start: Callable[[Any], bool] | None = None,
    stop: Callable[[Any], None] | None = None,
) -> int:
    """Create the node with ``make_node``, spin until shutdown, clean up; returns the exit code.

    A ``config_errors`` exception from ``make_node`` prints ``<name>: invalid configuration: ...``
    and returns 2. ``start(node)`` runs once before spinning (False: exit 1); ``stop(node)`` runs
    at shutdown before the node is destroyed.
    """
    import threading

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor

    from .dds import use_loopback

    sys.setswitchinterval(REALTIME_SWITCH_INTERVAL)
    use_loopback()  # DDS on this machine only, unless HEXA_DDS=network
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stopping = threading.Event()

    def on_signal(signum: int, frame: Any) -> None:
        if stopping.is_set():
            raise KeyboardInterrupt  # a second signal: do not wait for the clean stop
        stopping.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            node = make_node()
        except config_errors as exc:
            print(f"{name}: invalid configuration: {exc}", file=sys.stderr)
            rclpy.try_shutdown()
            return 2
        executor = EventsExecutor()
        executor.add_node(node)
        try:
            if start is not None and not start(node):
                return 1
            while rclpy.ok() and not stopping.is_set():
                executor.spin_once(timeout_sec=0.1)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            if stop is not None:
                stop(node)  # the deadline threads end while the context is valid
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown()
        return 0
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def stop_process(proc: subprocess.Popen[Any], timeout: float = 10.0) -> None:
    """End a node process we started: SIGINT (rclpy cleans up its shared-memory segments and
    recorders close their files), then SIGKILL if it has not exited within ``timeout`` s."""
    if proc.poll() is not None:
        return
    os.kill(proc.pid, signal.SIGINT)
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=timeout)
