"""Two processes over real DDS: a helper serves /hexa/solve_ik, this test calls it.

Both sides use localhost-only discovery, a domain ID of this test run and a temporary log dir.
"""

import os
import sys
from pathlib import Path

import pytest
from geometry_msgs.msg import Pose as PoseMsg
from rosproc import Client, session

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
def dds(tmp_path_factory):  # type: ignore[no-untyped-def]
    """Start the helper process and a client node; the session stops the helper by its PID."""
    cmd = [sys.executable, str(HELPER), "--max-seconds", str(4 * TIMEOUT_S)]
    with session(
        tmp_path_factory.mktemp("solve_ik_dds"), {"server": cmd}, DOMAIN_ID, "solve_ik_test_client"
    ) as client:
        yield client


def _call(client: Client, request: SolveIK.Request) -> SolveIK.Response:
    return client.call(SolveIK, SERVICE, request)


def test_home_pose_matches_library(dds):
    geometry = Geometry.default()
    home = geometry.home_pose()
    expected = [float(q) for q in inverse(geometry, home)]

    response = _call(dds, SolveIK.Request(pose=_pose_msg(home)))

    assert response.success, response.message
    assert list(response.positions) == pytest.approx(expected, abs=1e-12)
    assert response.condition_number == pytest.approx(condition_number(geometry, home), rel=1e-12)


def test_reference_unwraps_the_answer(dds):
    geometry = Geometry.default()
    home = geometry.home_pose()
    reference = [q + 2 * 3.141592653589793 for q in geometry.home_angles]

    response = _call(dds, SolveIK.Request(pose=_pose_msg(home), reference=reference))

    assert response.success, response.message
    assert list(response.positions) == pytest.approx(reference, abs=1e-12)


def test_unreachable_pose_reports_why(dds):
    request = SolveIK.Request(pose=_pose_msg(Pose(position=(0.0, 0.0, 1.0))))

    response = _call(dds, request)

    assert response.success is False
    assert response.message.strip()
