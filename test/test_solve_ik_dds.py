"""Two processes over real DDS: a helper serves /hexa/solve_ik, this test calls it.

Both sides use localhost-only discovery, a domain ID of this test run and a temporary log dir.
"""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from geometry_msgs.msg import Pose as PoseMsg
from procs import stop
from rclpy.executors import SingleThreadedExecutor

from hexa_kinematics import Geometry, Pose, condition_number, inverse
from hexa_msgs_py.srv import SolveIK

HELPER = Path(__file__).resolve().parent / "helpers" / "solve_ik_server.py"
SERVICE = "/hexa/solve_ik"
# 20..99: away from the usual 0 and from tools/env.sh's 73 most of the time; per run, so two
# test runs on one machine do not answer each other's calls.
DOMAIN_ID = 20 + os.getpid() % 80
TIMEOUT_S = 30.0


def _pose_msg(pose: Pose) -> PoseMsg:
    msg = PoseMsg()
    msg.position.x, msg.position.y, msg.position.z = pose.position
    (msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w) = pose.quaternion
    return msg


@pytest.fixture(scope="module")
def dds(tmp_path_factory):
    """Start the helper process and a client node; yield both; stop the helper by its PID."""
    tmp = tmp_path_factory.mktemp("solve_ik_dds")
    log = tmp / "server.out"
    with pytest.MonkeyPatch.context() as mp, open(log, "w") as out:
        # rcl reads these at init, in this process and (inherited) in the helper.
        mp.setenv("ROS_DOMAIN_ID", str(DOMAIN_ID))
        mp.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        mp.setenv("ROS_LOG_DIR", str(tmp / "ros_log"))
        proc = subprocess.Popen(
            [sys.executable, str(HELPER), "--max-seconds", str(4 * TIMEOUT_S)],
            stdout=out,
            stderr=subprocess.STDOUT,
            env=os.environ.copy(),
        )
        context = rclpy.Context()
        try:
            rclpy.init(context=context, domain_id=DOMAIN_ID)
            node = rclpy.create_node("solve_ik_test_client", context=context)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            yield node, executor, proc, log
            executor.shutdown()
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
            stop(proc)


def _call(node, executor, proc, log: Path, request: SolveIK.Request) -> SolveIK.Response:
    client = node.create_client(SolveIK, SERVICE)
    deadline = time.monotonic() + TIMEOUT_S
    while not client.wait_for_service(timeout_sec=0.2):
        assert proc.poll() is None, f"server exited early:\n{log.read_text()}"
        assert time.monotonic() < deadline, f"{SERVICE} did not appear:\n{log.read_text()}"
    future = client.call_async(request)
    # Not spin_until_future_complete: with these rclpy wheels it leaks tasks per call.
    while not future.done():
        assert time.monotonic() < deadline, f"no answer from {SERVICE}:\n{log.read_text()}"
        executor.spin_once(timeout_sec=0.1)
    node.destroy_client(client)
    return future.result()


def test_home_pose_matches_library(dds):
    geometry = Geometry.default()
    home = geometry.home_pose()
    expected = [float(q) for q in inverse(geometry, home)]

    response = _call(*dds, SolveIK.Request(pose=_pose_msg(home)))

    assert response.success, response.message
    assert list(response.positions) == pytest.approx(expected, abs=1e-12)
    assert response.condition_number == pytest.approx(condition_number(geometry, home), rel=1e-12)


def test_reference_unwraps_the_answer(dds):
    geometry = Geometry.default()
    home = geometry.home_pose()
    reference = [q + 2 * 3.141592653589793 for q in geometry.home_angles]

    response = _call(*dds, SolveIK.Request(pose=_pose_msg(home), reference=reference))

    assert response.success, response.message
    assert list(response.positions) == pytest.approx(reference, abs=1e-12)


def test_unreachable_pose_reports_why(dds):
    request = SolveIK.Request(pose=_pose_msg(Pose(position=(0.0, 0.0, 1.0))))

    response = _call(*dds, request)

    assert response.success is False
    assert response.message.strip()
