"""System-test scaffolding: processes under test plus one outside ROS client node.

``session(...)`` starts the given commands with DDS kept on this machine (a domain id of the
test, localhost discovery, ROS logs in the test's tmp dir), creates a client node, yields a
:class:`Client`, and stops every process by its PID at the end.
"""

from __future__ import annotations

import os
import subprocess
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import rclpy
from procs import stop
from rclpy.executors import SingleThreadedExecutor

TIMEOUT_S = 30.0


class Client:
    """The outside node: waits, spins, calls services, and notices a process that died."""

    def __init__(
        self, node: Any, executor: Any, procs: dict[str, subprocess.Popen], logs: dict[str, Path]
    ) -> None:
        self.node, self.executor, self.procs, self.logs = node, executor, procs, logs

    def check_alive(self) -> None:
        for name, p in self.procs.items():
            assert p.poll() is None, f"{name} exited:\n{self.logs[name].read_text()[-4000:]}"

    def wait(
        self,
        pred: Callable[[], Any],
        what: str,
        timeout: float = TIMEOUT_S,
        detail: Callable[[], Any] | None = None,
    ) -> None:
        end = time.monotonic() + timeout
        while not pred():
            self.check_alive()
            if time.monotonic() >= end:
                extra = f"; {detail()}" if detail is not None else ""
                raise AssertionError(f"timed out waiting for {what}{extra}")
            self.executor.spin_once(timeout_sec=0.01)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def call(self, srv_type: Any, name: str, request: Any) -> Any:
        client = self.node.create_client(srv_type, name)
        self.wait(lambda: client.wait_for_service(timeout_sec=0.0), f"service {name}")
        future = client.call_async(request)
        # Not spin_until_future_complete: with these rclpy wheels it leaks tasks per call.
        self.wait(future.done, f"answer from {name}")
        self.node.destroy_client(client)
        return future.result()


@contextmanager
def session(
    tmp: Path, commands: dict[str, list[str]], domain_id: int, client_name: str
) -> Iterator[Client]:
    env = dict(
        os.environ,
        ROS_DOMAIN_ID=str(domain_id),
        ROS_LOG_DIR=str(tmp / "ros_log"),
    )
    procs: dict[str, subprocess.Popen] = {}
    logs: dict[str, Path] = {}
    context = rclpy.Context()
    try:
        for name, cmd in commands.items():
            logs[name] = tmp / f"{name}.out"
            with open(logs[name], "w") as out:
                procs[name] = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env)
        rclpy.init(context=context, domain_id=domain_id)
        node = rclpy.create_node(client_name, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        try:
            yield Client(node, executor, procs, logs)
        finally:
            executor.shutdown()
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        for p in procs.values():
            stop(p)
