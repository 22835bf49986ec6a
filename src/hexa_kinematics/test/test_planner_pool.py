"""PlannerPool: GoalStream planning in a worker process gives what planning here gives."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest

import hexa_kinematics as hk
from hexa_kinematics.goal_stream import GoalStatusCode, GoalStream, Waypoint
from hexa_kinematics.motion import MotionLimits
from hexa_kinematics.planner_pool import PlannerPool

G = hk.Geometry.default()
Z0 = G.home_pose().position[2]


@pytest.fixture(scope="module")
def pool():  # type: ignore[no-untyped-def]
    p = PlannerPool()
    yield p
    p.close()


def test_same_trajectories_and_rejections_as_planning_here(pool: PlannerPool) -> None:
    here, there = GoalStream(G, MotionLimits(), 500.0), GoalStream(G, MotionLimits(), 500.0, pool)
    goal = ((0.01, -0.005, Z0 + 0.01), hk.quaternion_from_rpy(0.05, 0.0, 0.3))
    a, b = here.pose_goal(1.0, *goal), there.pose_goal(1.0, *goal)
    assert [(e.status, e.text) for e in a] == [(e.status, e.text) for e in b]
    assert here.traj is not None and there.traj is not None
    np.testing.assert_array_equal(here.traj.angles, there.traj.angles)
    np.testing.assert_array_equal(here.traj.velocities, there.traj.velocities)
    wps = [Waypoint((0.0, 0.0, Z0), hk.quaternion_from_rpy(0.0, 0.0, 0.2), 2.0),
           Waypoint((0.01, 0.0, Z0), hk.quaternion_from_rpy(0.0, 0.0, 0.0), 3.0)]  # fmt: skip
    a, b = here.trajectory_goal(2.0, wps), there.trajectory_goal(2.0, wps)
    assert [(e.status, e.text) for e in a] == [(e.status, e.text) for e in b]
    np.testing.assert_array_equal(here.traj.angles, there.traj.angles)
    # Rejected in the worker: the same reason (the exception comes back with its message).
    fast = MotionLimits(linear_velocity=0.001)
    here2, there2 = GoalStream(G, fast, 500.0), GoalStream(G, fast, 500.0, pool)
    timed = [Waypoint((0.02, 0.0, Z0), hk.quaternion_from_rpy(0.0, 0.0, 0.0), 0.1)]
    a, b = here2.trajectory_goal(0.0, timed), there2.trajectory_goal(0.0, timed)
    assert a[0].status == b[0].status == GoalStatusCode.REJECTED
    assert a[0].text == b[0].text and a[0].text
    assert pool.calls == 3  # the rejection came from the worker too


def test_a_dead_worker_is_replaced(pool: PlannerPool) -> None:
    for pid in list(pool._pool._processes):  # the worker, ours (started by the pool)
        os.kill(pid, signal.SIGKILL)
    s = GoalStream(G, MotionLimits(), 500.0, pool)
    ev = s.pose_goal(0.0, (0.0, 0.0, Z0 + 0.01), (0.0, 0.0, 0.0, 1.0))
    assert ev[-1].status == GoalStatusCode.ACTIVE, ev
    assert pool.restarts == 1


def test_bad_timeout() -> None:
    with pytest.raises(ValueError, match="timeout"):
        PlannerPool(timeout=0.0)
