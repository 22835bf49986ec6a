"""Goals as actions that tell the truth: MoveToPose and FollowPath against the running suite.

The suite runs as ``all_in_one`` (ik_service, controller, hil_bridge and the C target as its own
process on hexa_ipc, as ``make demo`` runs it); this test is another process, an ordinary rclpy
node with action clients, over DDS on localhost. What must hold:

- with the controller DISABLED a goal is refused (ABORTED, code REJECTED, the reason) and the
  setpoints do not move;
- a reachable goal sends feedback and SUCCEEDS with a measured error inside the tolerance, and the
  FK of the drive states this test receives agrees;
- a topic goal (/hexa/goal_pose) is SUCCEEDED on /hexa/goal_status only after measured arrival;
- a cancel mid-motion ends CANCELED and the setpoints stop without a jump; a new goal preempts the
  running one (ABORTED, code PREEMPTED);
- FollowPath (waypoints and timed) SUCCEEDS at the last pose;
- 500 malformed goals are all refused, the node stays up and no setpoint is ever NaN;
- an e-stop during a motion ends it ABORTED (code CONTROLLER, "ESTOP") with zero commands.
"""

from __future__ import annotations

import math
import os
import sys
from typing import Any

import numpy as np
import pytest
from actionlib_msgs.msg import GoalStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, QoSProfile
from rosproc import Client, session
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

import hexa_kinematics as hk
from hexa_msgs_py.action import FollowPath, MoveToPose

DOMAIN_ID = 20 + (os.getpid() + 53) % 80
G = hk.Geometry.default()
TOL_POS, TOL_ANG = 2e-4, math.radians(0.02)  # ik_service's defaults
# Most a setpoint may change in one 2 ms sample: the drive velocity limit (3 rad/s) plus margin.
MAX_STEP = 3.0 * 0.002 * 1.5


def pose_msg(pose: hk.Pose, frame: str = "hexa_base") -> PoseStamped:
    m = PoseStamped()
    m.header.frame_id = frame
    (m.pose.position.x, m.pose.position.y, m.pose.position.z) = pose.position
    q = pose.quaternion
    (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
     m.pose.orientation.w) = q  # fmt: skip
    return m


class Suite(Client):
    def __init__(self, base: Client) -> None:
        super().__init__(base.node, base.executor, base.procs, base.logs)
        n = self.node
        self.move = ActionClient(n, MoveToPose, "/hexa/move_to_pose")
        self.follow = ActionClient(n, FollowPath, "/hexa/follow_path")
        self.setpoints = self.joint_state_log("/hexa/drive_setpoints")
        self.states = self.joint_state_log("/hexa/drive_states")
        self.commands = self.joint_state_log("/hexa/drive_commands", "effort")
        self.status: list[GoalStatus] = []
        self.controller = ""
        n.create_subscription(GoalStatus, "/hexa/goal_status", self.status.append, 1000)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        n.create_subscription(String, "/hexa/controller/state", self._on_state, latched)
        self.pub_goal = n.create_publisher(PoseStamped, "/hexa/goal_pose", 10)

    def _on_state(self, msg: String) -> None:
        self.controller = msg.data

    def send(self, client: Any, goal: Any, feedback: list[Any] | None = None) -> Any:
        """The goal handle once the server answered."""
        self.wait(lambda: client.wait_for_server(timeout_sec=0.0), "the action server")
        cb = (lambda m: feedback.append(m.feedback)) if feedback is not None else None
        future = client.send_goal_async(goal, feedback_callback=cb)
        self.wait(future.done, "the goal response")
        handle = future.result()
        assert handle.accepted  # every well-typed goal is accepted; refusals come as results
        return handle

    def result(self, handle: Any, timeout: float = 60.0) -> Any:
        future = handle.get_result_async()
        self.wait(future.done, "the goal result", timeout=timeout)
        return future.result()

    def setpoint_pose(self) -> hk.Pose:
        """FK of the newest setpoint this test received."""
        return hk.forward(G, list(self.setpoints[-1]), G.home_pose())

    def wait_moving(self, axis: int, start: float, beyond: float) -> None:
        """Until the setpoints have moved ``beyond`` (m, signed) along ``axis`` from ``start``:
        the motion has started (when is the planner's and the machine's speed)."""
        sign = 1.0 if beyond > 0 else -1.0
        self.wait(lambda: sign * (self.setpoint_pose().position[axis] - start) > abs(beyond),
                  "the motion under way", detail=lambda: self.setpoint_pose().position)  # fmt: skip

    def measured_pose(self) -> hk.Pose:
        """FK of the newest drive state this test received."""
        return hk.forward(G, list(self.states[-1]), G.home_pose())

    def wait_measured_at(self, target: hk.Pose) -> None:
        """Until the drive states this test receives itself put the platform at ``target``
        (within twice ik_service's tolerance): the truth, independent of the node's word. They
        may come after the result, on a loaded machine: waited for, not sampled once."""

        def there() -> bool:
            dp, da = self.measured_pose().distance(target)
            return dp < 2 * TOL_POS and da < 2 * TOL_ANG

        self.wait(there, "drive states at the target",
                  detail=lambda: self.measured_pose().distance(target))  # fmt: skip

    def ensure_enabled(self) -> None:
        """ENABLED, from whatever state an earlier test left (reset after a fault/e-stop)."""
        if self.controller.startswith("ENABLED"):
            return
        if not self.controller.startswith("DISABLED"):
            res = self.call(Trigger, "/hexa/controller/reset", Trigger.Request())
            assert res.success, res.message
            self.wait(lambda: self.controller.startswith("DISABLED"), "the controller DISABLED")
        self.enable()

    def enable(self) -> None:
        res = self.call(SetBool, "/hexa/controller/enable", SetBool.Request(data=True))
        assert res.success, res.message
        self.wait(lambda: self.controller.startswith("ENABLED"), "the controller ENABLED",
                  detail=lambda: self.controller)  # fmt: skip


def move_goal(pose: hk.Pose, **kw: Any) -> MoveToPose.Goal:
    return MoveToPose.Goal(target=pose_msg(pose), **kw)


def home_plus(dx: float = 0.0, dy: float = 0.0, dz: float = 0.0, yaw: float = 0.0) -> hk.Pose:
    return hk.Pose.from_rpy(dx, dy, G.home_height + dz, 0.0, 0.0, yaw)


def max_step(samples: list[tuple[float, ...]]) -> float:
    a = np.asarray(samples)
    return float(np.abs(np.diff(a, axis=0)).max()) if len(a) > 1 else 0.0


@pytest.fixture(scope="module")
def suite(tmp_path_factory):  # type: ignore[no-untyped-def]
    tmp = tmp_path_factory.mktemp("goal_actions")
    cmd = [sys.executable, "-m", "hexa_bringup.all_in_one", "--channel", f"hexa_act_{os.getpid()}",
           "--nodes", "ik_service,controller,hil_bridge,target_sim"]  # fmt: skip
    with session(tmp, {"all_in_one": cmd}, DOMAIN_ID, "goal_actions_test") as base:
        s = Suite(base)
        s.wait(lambda: "all_in_one: running" in s.logs["all_in_one"].read_text(), "the suite",
               timeout=60.0)  # fmt: skip
        s.wait(lambda: len(s.states) > 50 and s.controller, "drive states and controller state",
               detail=lambda: (len(s.states), s.controller))  # fmt: skip
        yield s


def test_a_goal_while_the_controller_is_disabled_is_refused(suite: Suite) -> None:
    assert suite.controller.startswith("DISABLED"), suite.controller
    before = len(suite.setpoints)
    handle = suite.send(suite.move, move_goal(home_plus(dz=0.005)))
    res = suite.result(handle)
    assert res.status == 6  # action_msgs/GoalStatus ABORTED
    assert res.result.code == MoveToPose.Result.REJECTED
    assert "controller is DISABLED" in res.result.message, res.result.message
    suite.spin(0.3)
    moved = np.abs(np.diff(np.asarray(suite.setpoints[before:]), axis=0)).max()
    # (while DISABLED they follow the measured drives, which stand still: an encoder count is
    # 6e-6 rad; a goal's motion would move them by milliradians)
    assert moved < 1e-5, f"the setpoints moved {moved} rad for a refused goal"


def test_a_reachable_goal_succeeds_where_the_drives_measure_it(suite: Suite) -> None:
    suite.enable()
    target = home_plus(dx=0.004, dz=0.006, yaw=0.05)
    feedback: list[Any] = []
    handle = suite.send(suite.move, move_goal(target), feedback)
    res = suite.result(handle)
    r = res.result
    assert res.status == 4, r.message  # SUCCEEDED
    assert r.code == MoveToPose.Result.REACHED and r.message.startswith("reached"), r.message
    assert 0.0 <= r.position_error <= TOL_POS and 0.0 <= r.angle_error <= TOL_ANG, r
    assert feedback, "no feedback while moving"
    assert all(0.0 <= f.progress <= 1.0 and f.time_left >= 0.0 for f in feedback)
    assert feedback[-1].max_following_error >= 0.0
    suite.wait_measured_at(target)  # the truth, from the drive states this test receives


def test_a_topic_goal_succeeds_only_after_measured_arrival(suite: Suite) -> None:
    suite.ensure_enabled()
    suite.status.clear()
    target = home_plus(dz=-0.004)
    suite.pub_goal.publish(pose_msg(target))
    suite.wait(lambda: any(s.status in (3, 4, 5) for s in suite.status), "the goal's end",
               detail=lambda: [(s.goal_id.id, s.status, s.text) for s in suite.status])  # fmt: skip
    end = next(s for s in suite.status if s.status in (3, 4, 5))
    assert end.status == 3 and end.text.startswith("reached: measured"), end.text
    suite.wait_measured_at(target)


#: Motions a test acts on while they run (cancel, preempt, e-stop) go at a tenth of the speed
#: limit: 30 mm take 6 s, so the test's request comes while they run. Should a stall of a
#: process delay it past the motion's end (the goal then ends REACHED), the test says so and
#: acts on a new motion, three times at most: when a request arrives is the machine's speed.
SLOW = 0.1


def _stopped_before(res: Any, what: str, attempt: int) -> bool:
    """True when the goal ended REACHED: the request came after the motion's end."""
    if res.status == 4 and res.result.code == MoveToPose.Result.REACHED:
        print(f"{what}, attempt {attempt}: the motion ended before the request: again")
        return True
    return False


def test_cancel_stops_smoothly_and_ends_canceled(suite: Suite) -> None:
    for attempt in range(1, 4):
        suite.ensure_enabled()
        first = len(suite.setpoints)
        x0 = suite.setpoint_pose().position[0]
        sign = -1.0 if attempt % 2 else 1.0  # away and back
        handle = suite.send(suite.move, move_goal(home_plus(dx=x0 + sign * 0.03),
                                                  velocity_scaling=SLOW))  # fmt: skip
        suite.wait_moving(0, x0, sign * 0.001)
        x_cancel = suite.setpoint_pose().position[0]
        cancel = handle.cancel_goal_async()
        suite.wait(cancel.done, "the cancel response")
        res = suite.result(handle)
        if not _stopped_before(res, "cancel", attempt):
            break
    assert res.status == 5, res.result.message  # CANCELED
    assert res.result.code == MoveToPose.Result.CANCELED
    assert res.result.message.startswith("canceled"), res.result.message
    suite.spin(0.3)
    seen = suite.setpoints[first:]
    assert max_step(seen) < MAX_STEP, max_step(seen)  # never a jump
    tail = seen[-100:]
    assert max_step(tail) < 1e-12, "the setpoints did not come to rest"
    x = hk.forward(G, list(tail[-1]), G.home_pose()).position[0]
    # braking goes on a little in the direction it moved, and stops well before the goal
    assert sign * (x_cancel - x0) - 1e-6 <= sign * (x - x0) < 0.029, (x0, x_cancel, x)


def test_a_new_goal_preempts_the_running_one(suite: Suite) -> None:
    for attempt in range(1, 4):
        suite.ensure_enabled()
        y0 = suite.setpoint_pose().position[1]
        sign = 1.0 if attempt % 2 else -1.0
        first = suite.send(suite.move, move_goal(home_plus(dy=y0 + sign * 0.02),
                                                 velocity_scaling=SLOW))  # fmt: skip
        suite.wait_moving(1, y0, sign * 0.001)
        target = home_plus(dy=y0 - sign * 0.005)
        second = suite.send(suite.move, move_goal(target))
        res1, res2 = suite.result(first), suite.result(second)
        if res2.status == 6 and "each plan took so long" in res2.result.message:
            # a preemption planned from the moving state, too slowly each time (the planner
            # runs at a lower priority: a loaded machine); the right answer: refused, the
            # running goal goes on. Again.
            print(f"preemption, attempt {attempt}: {res2.result.message}")
            continue
        assert res2.status == 4 and res2.result.code == MoveToPose.Result.REACHED, res2.result
        if not _stopped_before(res1, "preemption", attempt):
            break
    assert res1.status == 6 and res1.result.code == MoveToPose.Result.PREEMPTED, res1.result
    assert "preempted by" in res1.result.message


@pytest.mark.parametrize("timed", [False, True])
def test_follow_path_succeeds_at_the_last_pose(suite: Suite, timed: bool) -> None:
    suite.ensure_enabled()
    poses = [home_plus(dx=0.005), home_plus(dx=0.005, dy=0.005), home_plus(dz=0.003, yaw=0.1)]
    path = Path()
    path.header.frame_id = "hexa_base"
    for i, p in enumerate(poses):
        ps = pose_msg(p)
        if timed:
            ps.header.stamp.sec = i + 1  # seconds after receipt (the path's stamp is zero)
        path.poses.append(ps)
    feedback: list[Any] = []
    res = suite.result(suite.send(suite.follow, FollowPath.Goal(path=path, timed=timed), feedback))
    assert res.status == 4, res.result.message
    assert res.result.code == FollowPath.Result.REACHED
    assert res.result.position_error <= TOL_POS and res.result.angle_error <= TOL_ANG
    assert feedback
    suite.wait_measured_at(poses[-1])


def test_an_empty_or_too_long_path_is_refused(suite: Suite) -> None:
    suite.ensure_enabled()
    empty = suite.result(suite.send(suite.follow, FollowPath.Goal(path=Path())))
    assert empty.status == 6 and empty.result.code == FollowPath.Result.REJECTED
    assert "has no poses" in empty.result.message, empty.result.message
    long = Path()
    long.poses = [pose_msg(home_plus(dz=0.001))] * 20001  # max_path_poses: 20000
    res = suite.result(suite.send(suite.follow, FollowPath.Goal(path=long)))
    assert res.status == 6 and res.result.code == FollowPath.Result.REJECTED
    assert "20001 poses; at most 20000" in res.result.message, res.result.message


def test_malformed_goals_are_all_refused(suite: Suite) -> None:
    nan, inf = float("nan"), float("inf")
    bad: list[Any] = []
    for i in range(500):
        kind = i % 5
        g = move_goal(home_plus(dz=0.002))
        p, o = g.target.pose.position, g.target.pose.orientation
        if kind == 0:
            p.x = nan
        elif kind == 1:
            o.x = o.y = o.z = o.w = 0.0
        elif kind == 2:
            g.target.header.frame_id = "map"
        elif kind == 3:
            p.z = 5.0  # unreachable
        else:
            g.velocity_scaling, p.y = (-1.0, inf) if i % 2 else (2.0, 0.0)
        bad.append(g)
    suite.wait(lambda: suite.move.wait_for_server(timeout_sec=0.0), "the action server")
    results: list[Any] = []
    # In waves of 10: an action's goal service, like any ROS service, queues 10 requests by
    # default (KEEP_LAST 10), so a client that sends 500 at once loses most before the server
    # reads them.
    for k in range(0, len(bad), 10):
        sent = [suite.move.send_goal_async(g) for g in bad[k : k + 10]]
        suite.wait(lambda sent=sent: all(f.done() for f in sent), "goal responses")
        wave = [f.result().get_result_async() for f in sent]
        suite.wait(lambda wave=wave: all(f.done() for f in wave), "results")
        results += wave
    codes = [f.result().result.code for f in results]
    assert codes == [MoveToPose.Result.REJECTED] * 500, sorted(set(codes))
    assert all(f.result().status == 6 for f in results)
    sp = np.asarray(suite.setpoints[:])
    assert np.isfinite(sp).all(), "a setpoint was not finite"
    suite.check_alive()


def test_an_estop_during_a_motion_aborts_it_with_zero_commands(suite: Suite) -> None:
    for attempt in range(1, 4):
        suite.ensure_enabled()  # (after an e-stop: reset, then enable)
        x0 = suite.setpoint_pose().position[0]
        sign = 1.0 if attempt % 2 else -1.0
        handle = suite.send(suite.move, move_goal(home_plus(dx=x0 + sign * 0.03),
                                                  velocity_scaling=SLOW))  # fmt: skip
        suite.wait_moving(0, x0, sign * 0.001)
        res_estop = suite.call(Trigger, "/hexa/controller/estop", Trigger.Request())
        assert res_estop.success, res_estop.message
        res = suite.result(handle)
        if not _stopped_before(res, "e-stop", attempt):
            break
    assert res.status == 6 and res.result.code == MoveToPose.Result.CONTROLLER, res.result
    assert "ESTOP" in res.result.message, res.result.message
    # Commands published before the e-stop can still wait in this client's queue behind the
    # result (a loaded machine: seen once in CI): take them first, then look at what follows.
    suite.spin(0.3)
    suite.commands.clear()
    suite.spin(0.3)
    assert suite.commands and all(all(e == 0.0 for e in c) for c in suite.commands)
    # and the setpoints stay on the drives (held there while nothing follows them)
    suite.spin(0.3)
    gap = np.abs(np.asarray(suite.setpoints[-1]) - np.asarray(suite.states[-1])).max()
    assert gap < 1e-3, f"setpoint {gap} rad from the drives after the e-stop"
