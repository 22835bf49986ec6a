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
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

TIMEOUT_S = 30.0


class JointStateLog:
    """Every JointState on a topic, read as a list (``len``, index, slice, ``clear``): of one
    field's tuples (``field``, e.g. "position"), or of the messages (``field=None``).

    A 500 Hz topic costs a Python client most of a core if the executor runs a callback for
    each sample (three such topics starve a 2-core machine, and the client falls seconds
    behind). So the subscription lives on a node no executor spins: its samples wait in the
    DDS reader (KEEP_LAST ``depth``) and are taken as CDR bytes in one go, with no wait set,
    whenever the client waits or the test reads the log; a sample is decoded when it is read.
    """

    def __init__(
        self,
        node: Any,
        topic: str,
        field: str | None = "position",
        depth: int = 2000,
        msg_type: Any = JointState,
    ) -> None:
        self._field, self._type = field, msg_type  # (any message type, with field=None)
        self._sub = node.create_subscription(msg_type, topic, lambda _: None, depth, raw=True)
        self._raw: list[bytes] = []
        self._cache: dict[int, Any] = {}

    def drain(self) -> None:
        """Take every sample waiting in the reader."""
        sub = self._sub
        with sub.handle:
            while (taken := sub.handle.take_message(self._type, True)) is not None:
                self._raw.append(taken[0])

    def _decode(self, i: int) -> Any:
        v = self._cache.get(i)
        if v is None:
            msg = deserialize_message(self._raw[i], self._type)
            v = self._cache[i] = msg if self._field is None else tuple(getattr(msg, self._field))
        return v

    def __len__(self) -> int:
        self.drain()
        return len(self._raw)

    def __bool__(self) -> bool:
        return len(self) > 0

    def __getitem__(self, k: int | slice) -> Any:
        n = len(self)
        if isinstance(k, slice):
            return [self._decode(i) for i in range(*k.indices(n))]
        return self._decode(range(n)[k])

    def __iter__(self) -> Iterator[Any]:
        return iter(self[:])

    def clear(self) -> None:
        self.drain()
        self._raw.clear()
        self._cache.clear()


class Client:
    """The outside node: waits, spins, calls services, and notices a process that died."""

    def __init__(
        self, node: Any, executor: Any, procs: dict[str, subprocess.Popen], logs: dict[str, Path]
    ) -> None:
        self.node, self.executor, self.procs, self.logs = node, executor, procs, logs
        self._side: Any = None
        self._joint_logs: list[JointStateLog] = []
        self._drained = 0.0

    def joint_state_log(
        self,
        topic: str,
        field: str | None = "position",
        msg_type: Any = JointState,
        depth: int = 2000,
    ) -> JointStateLog:
        """A :class:`JointStateLog` of ``topic`` (of ``msg_type`` messages with ``field=None``),
        drained while this client waits or spins. ``depth``: the reader's KEEP_LAST history,
        what a stall of this process between two drains may leave waiting."""
        if self._side is None:  # a node of the same context that no executor spins
            name = f"{self.node.get_name()}_logs"
            self._side = rclpy.create_node(name, context=self.node.context)
        log = JointStateLog(self._side, topic, field, depth=depth, msg_type=msg_type)
        self._joint_logs.append(log)
        return log

    def spin_once(self, timeout: float = 0.01) -> None:
        """One step of the executor; every 50 ms the joint-state logs are drained too."""
        self.executor.spin_once(timeout_sec=timeout)
        now = time.monotonic()
        if now - self._drained > 0.05:  # well inside a reader's 2000 samples at 500 Hz
            self._drained = now
            for log in self._joint_logs:
                log.drain()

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
            self.spin_once()

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.spin_once()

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
