"""ik_service's payload over real DDS (docs/dynamics.md, "Torque-feasible plans and capacity
maps"): the payload parameters set at run time (bad values refused with the reason, nothing
applied), the efforts on /hexa/drive_setpoints, torque-infeasible goals rejected and
/hexa/check_payload."""

from __future__ import annotations

import os
import sys

import pytest
from actionlib_msgs.msg import GoalStatus
from geometry_msgs.msg import Point, PoseStamped
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rosproc import Client, session
from sensor_msgs.msg import JointState

import hexa_kinematics as hk
from hexa_kinematics.dynamics import DynamicsModel, Payload, gravity_torques
from hexa_msgs_py.srv import CheckPayload

DOMAIN_ID = 20 + (os.getpid() + 61) % 80
G = hk.Geometry.default()
MODEL = DynamicsModel.default()
HOME = G.home_pose()


def double(name: str, value: float) -> Parameter:
    return Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                     double_value=value))


def doubles(name: str, values: list[float]) -> Parameter:
    return Parameter(name=name, value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=values))


class PayloadClient(Client):
    def __init__(self, base: Client) -> None:
        super().__init__(base.node, base.executor, base.procs, base.logs)
        self.setpoints: list[JointState] = []
        self.status: list[GoalStatus] = []
        self.node.create_subscription(JointState, "/hexa/drive_setpoints", self.setpoints.append,
                                      100)
        self.node.create_subscription(GoalStatus, "/hexa/goal_status", self.status.append, 100)
        self.pub_goal = self.node.create_publisher(PoseStamped, "/hexa/goal_pose", 10)

    def set(self, *params: Parameter) -> tuple[bool, str]:
        req = SetParametersAtomically.Request(parameters=list(params))
        r = self.call(SetParametersAtomically, "/ik_service/set_parameters_atomically", req).result
        return r.successful, r.reason

    def effort(self) -> list[float]:
        self.setpoints.clear()
        self.wait(lambda: len(self.setpoints) > 5, "setpoints")
        return list(self.setpoints[-1].effort)


@pytest.fixture(scope="module")
def client(tmp_path_factory):  # type: ignore[no-untyped-def]
    cmd = [sys.executable, "-m", "hexa_kinematics.ik_service_node", "--ros-args",
           "-p", "confirm_arrival:=false", "-p", "hold_first_feedback:=false"]  # fmt: skip
    with session(tmp_path_factory.mktemp("ik_payload_dds"), {"ik_service": cmd}, DOMAIN_ID,
                 "ik_payload_test_client") as base:
        c = PayloadClient(base)
        c.wait(lambda: len(c.setpoints) > 20, "setpoints streaming")
        yield c


def test_the_idle_setpoint_carries_the_gravity_torque(client: PayloadClient) -> None:
    assert client.effort() == pytest.approx(gravity_torques(MODEL, HOME), abs=1e-12)


def test_bad_payload_values_are_refused_with_the_reason(client: PayloadClient) -> None:
    before = client.effort()
    for params, word in (
        ((double("payload_mass", -2.0),), "payload_mass"),
        ((doubles("payload_com", [0.0, 0.1]),), "payload_com"),
        ((doubles("payload_inertia", [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),), "payload_inertia"),
        # atomically: a good mass with a bad centre of mass applies neither
        ((double("payload_mass", 3.0), doubles("payload_com", [0.0, float("nan"), 0.0])),
         "payload_com"),
    ):
        ok, reason = client.set(*params)
        assert not ok and word in reason, reason
    single = client.call(SetParameters, "/ik_service/set_parameters",
                         SetParameters.Request(parameters=[double("payload_mass", -1.0)]))
    assert not single.results[0].successful
    assert client.effort() == before  # nothing was applied


def test_a_payload_set_at_run_time_is_used_from_then_on(client: PayloadClient) -> None:
    ok, reason = client.set(double("payload_mass", 3.0), doubles("payload_com", [0.0, 0.0, 0.05]))
    assert ok, reason
    heavy = MODEL.with_payload(Payload.point(3.0, (0.0, 0.0, 0.05)))
    assert client.effort() == pytest.approx(gravity_torques(heavy, HOME), abs=1e-12)
    # 18 kg: no pose near home can be held within the continuous limit: every goal is rejected
    ok, reason = client.set(double("payload_mass", 18.0))
    assert ok, reason
    goal = PoseStamped()
    goal.header.frame_id = "hexa_base"
    goal.pose.position.z = G.home_height + 0.005
    goal.pose.orientation.w = 1.0
    client.status.clear()
    client.pub_goal.publish(goal)
    client.wait(lambda: any(s.status == GoalStatus.REJECTED for s in client.status), "rejection")
    text = client.status[-1].text
    assert "drive_" in text and "continuous torque limit 4 N·m" in text, text
    ok, reason = client.set(double("payload_mass", 0.0))
    assert ok, reason


def test_check_payload_answers_for_poses_and_paths(client: PayloadClient) -> None:
    pose = PoseStamped().pose
    pose.position.z = G.home_height
    pose.orientation.w = 1.0
    com = Point(x=0.0, y=0.0, z=0.05)
    res = client.call(CheckPayload, "/hexa/check_payload",
                      CheckPayload.Request(poses=[pose], payload_mass=3.0, payload_com=com))
    assert res.feasible, res.message
    from hexa_kinematics.dynamics.capacity import payload_capacity

    cap = payload_capacity(MODEL, [HOME.position], [HOME.quaternion], (0.0, 0.0, 0.05))
    assert res.max_payload == pytest.approx(float(cap.max_payload[0]), rel=1e-9)
    res = client.call(CheckPayload, "/hexa/check_payload", CheckPayload.Request(
        poses=[pose], payload_mass=res.max_payload * 1.01, payload_com=com))
    assert not res.feasible and "cannot hold" in res.message
    up = PoseStamped().pose
    up.position.x, up.position.z, up.orientation.w = 0.01, G.home_height + 0.01, 1.0
    res = client.call(CheckPayload, "/hexa/check_payload", CheckPayload.Request(
        poses=[up, pose], payload_mass=3.0, payload_com=com, along_path=True))
    assert res.feasible and "along the path" in res.message, res.message
    assert 0.0 < res.worst_torque < 4.0 and res.worst_drive.startswith("drive_")
    bad = client.call(CheckPayload, "/hexa/check_payload", CheckPayload.Request(
        poses=[], payload_mass=3.0, payload_com=com))
    assert not bad.feasible and "no poses" in bad.message
