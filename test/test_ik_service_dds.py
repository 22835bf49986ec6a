"""ik_service over real DDS: the node runs in its own process; this test is an outside ROS node
publishing goals and calling the services."""

from __future__ import annotations

import math
import os
import random
import subprocess
import sys
import time
from pathlib import Path

import pytest
from actionlib_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
from rosproc import Client, session
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

import hexa_kinematics as hk
from hexa_msgs_py.srv import SolveFK, SolveIK

DOMAIN_ID = 20 + (os.getpid() + 53) % 80
TIMEOUT_S = 30.0
G = hk.Geometry.default()


def pose_stamped(pose: hk.Pose, frame: str = "hexa_base") -> PoseStamped:
    m = PoseStamped()
    m.header.frame_id = frame
    m.pose.position.x, m.pose.position.y, m.pose.position.z = pose.position
    q = pose.quaternion
    m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = q
    return m


class IkClient(Client):
    def __init__(self, base: Client) -> None:
        super().__init__(base.node, base.executor, base.procs, base.logs)
        node = self.node
        self.setpoints: list[JointState] = []
        self.status: list[GoalStatus] = []
        self.poses: list[PoseStamped] = []
        self.markers: list[MarkerArray] = []
        self.pub_goal = node.create_publisher(PoseStamped, "/hexa/goal_pose", 1000)
        self.pub_path = node.create_publisher(PathMsg, "/hexa/goal_path", 10)
        self.pub_states = node.create_publisher(JointState, "/hexa/drive_states", 10)
        node.create_subscription(JointState, "/hexa/drive_setpoints", self.setpoints.append, 100)
        node.create_subscription(GoalStatus, "/hexa/goal_status", self.status.append, 1000)
        node.create_subscription(PoseStamped, "/hexa/platform_pose", self.poses.append, 10)
        node.create_subscription(MarkerArray, "/hexa/markers", self.markers.append, 10)
        self.diag: dict[str, str] = {}
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name == "hexa/ik_service":
                self.diag = {kv.key: kv.value for kv in s.values}

    def last_status(self, prefix: str) -> GoalStatus | None:
        for s in reversed(self.status):
            if s.goal_id.id.startswith(prefix):
                return s
        return None


@pytest.fixture(scope="module")
def client(tmp_path_factory):  # type: ignore[no-untyped-def]
    # No drives here: a goal ends when its last setpoint is sent (test_goal_actions.py has the
    # measured arrival, with drives).
    cmd = [sys.executable, "-m", "hexa_kinematics.ik_service_node", "--ros-args",
           "-p", "confirm_arrival:=false"]  # fmt: skip
    with session(
        tmp_path_factory.mktemp("ik_service_dds"),
        {"ik_service": cmd},
        DOMAIN_ID,
        "ik_service_test_client",
    ) as base:
        c = IkClient(base)
        c.wait(lambda: len(c.setpoints) > 20, "setpoints streaming")
        yield c


def test_idle_stream_holds_home(client: IkClient) -> None:
    client.setpoints.clear()
    client.wait(lambda: len(client.setpoints) > 100, "100 setpoints")  # (the rate: bench/)
    last = client.setpoints[-1]
    assert list(last.name) == list(hk.JOINT_NAMES)
    assert list(last.position) == pytest.approx(list(G.home_angles), abs=1e-12)
    assert list(last.velocity) == [0.0] * 6


def test_pose_goal_ends_exactly_at_inverse(client: IkClient) -> None:
    goal = hk.Pose.from_rpy(0.01, -0.005, G.home_height + 0.01, 0.05, -0.03, 0.2)
    before = list(client.setpoints[-1].position)
    client.status.clear()
    client.pub_goal.publish(pose_stamped(goal))
    client.wait(
        lambda: (s := client.last_status("pose")) is not None and s.status == GoalStatus.SUCCEEDED,
        "goal reached",
    )
    assert any(s.status == GoalStatus.ACTIVE for s in client.status)
    client.spin(0.1)
    final = list(client.setpoints[-1].position)
    expected = hk.inverse(G, goal, before)
    assert max(abs(a - b) for a, b in zip(final, expected, strict=True)) < 1e-9
    assert list(client.setpoints[-1].velocity) == [0.0] * 6


def test_solve_ik_matches_the_library(client: IkClient) -> None:
    pose = hk.Pose.from_rpy(-0.01, 0.02, 0.2, 0.1, 0.0, -0.4)
    req = SolveIK.Request(pose=pose_stamped(pose).pose, reference=list(G.home_angles))
    res = client.call(SolveIK, "/hexa/solve_ik", req)
    assert res.success, res.message
    assert list(res.positions) == pytest.approx(list(hk.inverse(G, pose)), abs=1e-12)
    assert res.condition_number == pytest.approx(hk.condition_number(G, pose), rel=1e-9)
    bad = client.call(
        SolveIK,
        "/hexa/solve_ik",
        SolveIK.Request(pose=pose_stamped(hk.Pose.from_rpy(0, 0, 0.33)).pose),
    )
    assert not bad.success and "circle intersection" in bad.message


def test_solve_fk_returns_the_pose_and_all_modes(client: IkClient) -> None:
    pose = hk.Pose.from_rpy(0.005, 0.01, 0.22, 0.02, 0.03, 0.1)
    q = hk.inverse(G, pose)
    res = client.call(SolveFK, "/hexa/solve_fk", SolveFK.Request(positions=list(q)))
    assert res.success, res.message
    p = res.pose.position
    assert (p.x, p.y, p.z) == pytest.approx(pose.position, abs=1e-9)
    assert len(res.assembly_modes) == len(hk.forward_all(G, q))
    bad = client.call(SolveFK, "/hexa/solve_fk", SolveFK.Request(positions=[math.nan] * 6))
    assert not bad.success and bad.message


@pytest.mark.parametrize(
    ("goal", "words"),
    [
        (pose_stamped(hk.Pose.from_rpy(0, 0, 0.2), frame="map"), "frame_id"),
        (pose_stamped(hk.Pose.from_rpy(0, 0, 0.33)), "circle intersection"),
        (pose_stamped(hk.Pose.from_rpy(0.2, 0, 0.2)), "goal is unreachable"),
    ],
)
def test_bad_goals_are_rejected_and_change_nothing(client: Client, goal, words: str) -> None:  # type: ignore[no-untyped-def]
    held = list(client.setpoints[-1].position)
    n = len(client.status)
    client.pub_goal.publish(goal)
    client.wait(lambda: len(client.status) > n, "a goal status")
    s = client.status[-1]
    assert s.status == GoalStatus.REJECTED and words in s.text, s.text
    client.spin(0.2)
    assert list(client.setpoints[-1].position) == held


def test_nan_and_zero_quaternion_goals_are_rejected(client: IkClient) -> None:
    held = list(client.setpoints[-1].position)
    for mutate, words in (
        (lambda m: setattr(m.pose.position, "x", math.nan), "finite"),
        (lambda m: setattr(m.pose.orientation, "w", 0.0), "zero"),
    ):
        m = pose_stamped(hk.Pose.from_rpy(0, 0, 0.21))
        mutate(m)
        n = len(client.status)
        client.pub_goal.publish(m)
        client.wait(lambda n=n: len(client.status) > n, "a goal status")  # type: ignore[misc]
        assert client.status[-1].status == GoalStatus.REJECTED
        assert words in client.status[-1].text, client.status[-1].text
    client.spin(0.2)
    assert list(client.setpoints[-1].position) == held


def test_survives_1000_random_malformed_goals(client: IkClient) -> None:
    rng = random.Random(3)
    held = list(client.setpoints[-1].position)
    client.wait(lambda: "goals_rejected" in client.diag, "ik_service diagnostics")
    rejected0 = int(client.diag["goals_rejected"])
    accepted0 = int(client.diag["goals_accepted"])
    n0 = len(client.status)
    values = [math.nan, math.inf, -math.inf, 0.0, 1e308, -1e308, 5.0, -0.3]
    for k in range(1000):
        m = PoseStamped()
        m.header.frame_id = rng.choice(["", "hexa_base", "map", "x" * 50])
        for attr in ("x", "y", "z"):
            setattr(m.pose.position, attr, rng.choice(values))
        for attr in ("x", "y", "z", "w"):
            setattr(m.pose.orientation, attr, rng.choice(values))
        client.pub_goal.publish(m)
        if k % 20 == 19:
            # Pace the burst to what the node answers: DDS keep-last queues drop the oldest
            # samples when a reader falls behind, and that would be the test's doing, not the
            # node's.
            end = time.monotonic() + 5.0
            while len(client.status) - n0 < k - 40 and time.monotonic() < end:
                client.executor.spin_once(timeout_sec=0.005)
    client.wait(
        lambda: int(client.diag.get("goals_rejected", 0)) - rejected0 >= 990,
        "the node to reject the malformed goals",
        60.0,
    )
    client.spin(1.5)  # the next diagnostics
    assert int(client.diag["goals_accepted"]) == accepted0
    client.spin(0.3)
    assert all(s.status == GoalStatus.REJECTED for s in client.status[n0:])
    assert list(client.setpoints[-1].position) == held
    res = client.call(
        SolveIK, "/hexa/solve_ik", SolveIK.Request(pose=pose_stamped(G.home_pose()).pose)
    )
    assert res.success  # still alive and answering


def test_path_goal_with_arrival_times(client: IkClient) -> None:
    h = G.home_height
    path = PathMsg()
    path.header.frame_id = "hexa_base"
    for k, (x, t) in enumerate([(0.01, 1.0), (0.0, 2.0), (-0.01, 3.0)]):
        ps = pose_stamped(hk.Pose.from_rpy(x, 0.0, h, yaw=0.1 * (k + 1)))
        ps.header.stamp.sec = int(t)
        path.poses.append(ps)
    client.status.clear()
    client.pub_path.publish(path)
    client.wait(
        lambda: (s := client.last_status("path")) is not None and s.status == GoalStatus.SUCCEEDED,
        "path reached",
    )
    # planned to arrive 3 s after receipt (the pose stamps, the path's being zero): the node's
    # plan says so; that the stream then keeps to its plan's times is GoalStream's test, on a
    # simulated clock (src/hexa_kinematics/test/test_goal_stream.py), not a wall-clock one here
    active = [s.text for s in client.status if s.status == GoalStatus.ACTIVE]
    assert len(active) == 1 and active[0].startswith("accepted: "), active
    assert float(active[0].split()[1]) == pytest.approx(3.0, abs=0.01), active
    last_goal = hk.Pose.from_rpy(-0.01, 0.0, h, yaw=0.3)
    client.spin(0.05)
    final = list(client.setpoints[-1].position)
    assert final == pytest.approx(list(hk.inverse(G, last_goal, final)), abs=1e-9)


def test_platform_pose_from_drive_states(client: IkClient) -> None:
    pose = hk.Pose.from_rpy(0.01, 0.0, 0.215, 0.0, 0.02, 0.05)
    js = JointState()
    js.name = list(hk.JOINT_NAMES)
    js.position = list(hk.inverse(G, pose))
    client.poses.clear()
    for _ in range(5):
        client.pub_states.publish(js)
        client.spin(0.05)
    client.wait(lambda: bool(client.poses), "platform pose")
    p = client.poses[-1].pose.position
    assert (p.x, p.y, p.z) == pytest.approx(pose.position, abs=1e-9)
    assert client.poses[-1].header.frame_id == "hexa_base"
    client.wait(lambda: bool(client.markers), "markers")
    kinds = sorted(m.type for m in client.markers[-1].markers)
    assert len(kinds) == 4


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["-p", "control_rate:=5.0"], "control_rate"),
        (["-p", "linear_velocity:=-1.0"], "linear_velocity"),
        (["-p", "geometry_file:=/nonexistent.yaml"], "geometry_file"),
    ],
)
def test_invalid_parameters_stop_the_node_with_a_reason(tmp_path: Path, args, words) -> None:  # type: ignore[no-untyped-def]
    env = dict(
        os.environ,
        ROS_DOMAIN_ID=str(DOMAIN_ID),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_LOG_DIR=str(tmp_path),
    )
    r = subprocess.run(
        [sys.executable, "-m", "hexa_kinematics.ik_service_node", "--ros-args", *args],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    assert r.returncode == 2, r.stdout + r.stderr
    assert "invalid configuration" in r.stderr and words in r.stderr, r.stderr


def test_holds_the_first_measured_pose_then_hold_measured_while_idle(tmp_path: Path) -> None:
    """Drives that start away from home (real hardware): ik_service holds the first measured
    pose, not home, so the controller can enable; /hexa/ik_service/hold_measured takes the
    newest measured pose while idle and is refused while a goal is followed."""
    from std_srvs.srv import Trigger

    # (the drive states stop after these few: the goal's end is not what this test is about)
    cmd = [sys.executable, "-m", "hexa_kinematics.ik_service_node", "--ros-args",
           "-p", "confirm_arrival:=false"]  # fmt: skip
    with session(tmp_path, {"ik_service": cmd}, DOMAIN_ID + 1, "ik_hold_test") as base:
        c = IkClient(base)
        c.wait(lambda: len(c.setpoints) > 20, "setpoints streaming")
        assert list(c.setpoints[-1].position) == pytest.approx(list(G.home_angles), abs=1e-12)

        def measured(pose: hk.Pose) -> JointState:
            js = JointState()
            js.name = list(hk.JOINT_NAMES)
            js.position = list(hk.inverse(G, pose))
            return js

        def held(q: list[float]) -> bool:
            return bool(c.setpoints) and all(
                abs(a - b) < 1e-9 for a, b in zip(c.setpoints[-1].position, q, strict=True)
            )

        first = measured(hk.Pose.from_rpy(0.01, 0.0, G.home_height, 0.0, 0.02, 0.1))
        for _ in range(3):
            c.pub_states.publish(first)
            c.spin(0.05)
        c.wait(lambda: held(list(first.position)), "the first measured pose held")
        second = measured(hk.Pose.from_rpy(-0.01, 0.005, G.home_height, 0.0, 0.0, -0.1))
        for _ in range(3):
            c.pub_states.publish(second)
            c.spin(0.05)
        c.spin(0.3)
        assert held(list(first.position)), "latched once: a later state does not move it"
        res = c.call(Trigger, "/hexa/ik_service/hold_measured", Trigger.Request())
        assert res.success and "holding the measured pose" in res.message, res.message
        c.wait(lambda: held(list(second.position)), "the newest measured pose held")
        # A goal from there; while it is followed hold_measured is refused.
        goal = hk.Pose.from_rpy(0.0, 0.0, G.home_height + 0.01, 0.0, 0.0, 0.0)
        c.pub_goal.publish(pose_stamped(goal))
        c.wait(lambda: c.last_status("pose") is not None, "goal status")
        res = c.call(Trigger, "/hexa/ik_service/hold_measured", Trigger.Request())
        assert not res.success and "goal is being followed" in res.message, res.message
        c.wait(lambda: held(list(hk.inverse(G, goal))), "the goal reached", timeout=30.0)
