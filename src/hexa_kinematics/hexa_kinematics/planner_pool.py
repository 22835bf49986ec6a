"""Motion planning in a worker process (ROS-free), for processes with deadline threads.

Planning a goal is 20-150 ms of Python and numpy (the demo's 2,851-sample circle, the
5,892-sample yaw turn). In the all-in-one process every other thread then shares the GIL with
it: the bridge's receive thread fell behind by more than 20 ms and the controller faulted on
stale feedback, each time at the start of the circle. :class:`PlannerPool` is a
``planner`` for :class:`~hexa_kinematics.goal_stream.GoalStream`: it sends the planning call
(``plan_motion``, ``plan_path`` or ``plan_timed_path`` with its arguments, all picklable) to one
worker process started with ``spawn`` (never ``fork``: the parent has DDS threads) and waits for
the trajectory with the GIL released. A rejected goal's error comes back as the same exception
type with the same message.

The worker is started when the pool is made (about a second: numpy and hexa_kinematics import
there) and :meth:`PlannerPool.close` ends it. If the worker dies, the next goal starts a new
one and is planned there.
"""

from __future__ import annotations

import multiprocessing
import threading
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from .motion import Trajectory

__all__ = ["PlannerPool"]


WORKER_NICE = 19  #: the worker's niceness: it yields the CPU to every other thread of the machine


def _lower_priority() -> None:
    """In the worker: the lowest CPU share. On two cores a planning worker at normal priority
    preempted the control process's normal threads while one of them held the GIL, and the
    SCHED_FIFO host cycle then waited for it (a 26-48 ms stall at the yaw goal of the demo)."""
    import os

    try:
        os.nice(WORKER_NICE - os.nice(0))
    except OSError:  # not permitted (or not POSIX): plan at the priority we have
        pass


def _warm() -> bool:
    from . import motion, timed_path, torque_plans  # noqa: F401 - the imports are the warm-up

    return True


class PlannerPool:
    """A GoalStream ``planner`` that plans in one worker process (see the module docstring)."""

    def __init__(self, timeout: float = 30.0) -> None:
        if not timeout > 0.0:
            raise ValueError(f"timeout must be a positive number of seconds, got {timeout!r}")
        self.timeout = timeout
        self.calls = 0  #: planning calls sent to the worker (planned or rejected there)
        self.restarts = 0  #: times the worker had to be started again
        self._lock = threading.Lock()
        self._pool = self._start()

    @staticmethod
    def _start() -> ProcessPoolExecutor:
        pool = ProcessPoolExecutor(
            max_workers=1,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_lower_priority,
        )
        pool.submit(_warm)  # start the worker and its imports now, not at the first goal
        return pool

    def __call__(
        self, function: Callable[..., Trajectory], *args: Any, **kwargs: Any
    ) -> Trajectory:
        with self._lock:
            pool = self._pool
            self.calls += 1
        try:
            result = pool.submit(function, *args, **kwargs).result(timeout=self.timeout)
        except BrokenProcessPool:
            with self._lock:
                self.restarts += 1
                self._pool = pool = self._start()
            result = pool.submit(function, *args, **kwargs).result(timeout=self.timeout)
        return result

    def close(self) -> None:
        with self._lock:
            self._pool.shutdown(wait=True, cancel_futures=True)
