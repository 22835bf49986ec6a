"""Issue 14 (2): a flood of goals, bad and good, short and 10,000 poses long: every goal gets a
status (planned, rejected, or "busy" at once), and ik_service stays up and plans a goal after
it. Its stream timing is printed, not asserted (that is machine speed: docs/performance.md).

``HEXA_FLOOD_SCALE=5`` runs the issue's full-scale flood (2,000 bad poses and 500 paths, 50 of
them 10,000 poses long) instead of 400 + 40, and prints the node's RSS before and after."""

from __future__ import annotations

import math
import os
import sys
import time

from actionlib_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
from rosproc import session
from sensor_msgs.msg import JointState

import hexa_kinematics as hk

DOMAIN_ID = 20 + (os.getpid() + 97) % 80
SCALE = int(os.environ.get("HEXA_FLOOD_SCALE", "1"))  #: 5: the issue's full-scale flood
#: a path after every PATH_EVERY-th pose, of 10,000 poses after every BIG_EVERY-th
PATH_EVERY, BIG_EVERY = (10, 100) if SCALE == 1 else (4, 40)


def rss_mb(pid: int) -> float:
    """Resident memory of a process and its children (the planner pool's worker), MB."""
    total = 0.0
    pids = [pid]
    try:
        pids += [int(p) for p in open(f"/proc/{pid}/task/{pid}/children").read().split()]
    except OSError:
        pass
    for p in pids:
        try:
            for line in open(f"/proc/{p}/status"):
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1]) / 1024.0
        except OSError:
            pass
    return total


H = hk.Geometry.default().home_height


def stamped(i: int, x: float, y: float, z: float, q: tuple[float, ...], frame: str) -> PoseStamped:
    m = PoseStamped()
    m.header.frame_id = frame
    m.header.stamp.sec, m.header.stamp.nanosec = i, 0  # the goal's identity for this test
    m.pose.position.x, m.pose.position.y, m.pose.position.z = x, y, z
    m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = q
    return m


def path(i: int, n: int) -> PathMsg:
    msg = PathMsg()
    msg.header.frame_id = "hexa_base"
    msg.header.stamp.sec = i
    msg.poses = [
        stamped(0, 0.01 * math.cos(k / n * 6.28), 0.01 * math.sin(k / n * 6.28), H,
                (0.0, 0.0, 0.0, 1.0), "hexa_base")
        for k in range(n)
    ]  # fmt: skip
    return msg


def test_every_goal_gets_a_status(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # no drives here: a goal ends when its last setpoint is sent
    cmd = [sys.executable, "-m", "hexa_kinematics.ik_service_node", "--ros-args",
           "-p", "diagnostics_period:=0.2", "-p", "max_path_poses:=10000",
           "-p", "confirm_arrival:=false"]  # fmt: skip
    with session(tmp_path, {"ik_service": cmd}, DOMAIN_ID, "goal_flood_test") as c:
        status: list[GoalStatus] = []
        setpoints: list[float] = []
        diag: dict[str, str] = {}
        node = c.node
        node.create_subscription(GoalStatus, "/hexa/goal_status", status.append, 5000)
        node.create_subscription(
            JointState, "/hexa/drive_setpoints", lambda m: setpoints.append(time.monotonic()), 100
        )
        node.create_subscription(
            DiagnosticArray, "/diagnostics",
            lambda m: diag.update({kv.key: kv.value for s in m.status
                                   if s.name == "hexa/ik_service" for kv in s.values}),
            10,
        )  # fmt: skip
        pub_pose = node.create_publisher(PoseStamped, "/hexa/goal_pose", 5000)
        pub_path = node.create_publisher(PathMsg, "/hexa/goal_path", 100)
        c.wait(lambda: len(setpoints) > 20 and pub_pose.get_subscription_count() > 0
               and pub_path.get_subscription_count() > 0, "ik_service up")  # fmt: skip
        sent: dict[int, str] = {}
        bad = [
            (0.0, 0.0, H, (0.0, 0.0, 0.0, 0.0), "hexa_base"),  # zero quaternion
            (math.nan, 0.0, H, (0.0, 0.0, 0.0, 1.0), "hexa_base"),  # NaN
            (0.0, 0.0, 0.9, (0.0, 0.0, 0.0, 1.0), "hexa_base"),  # unreachable
            (0.0, 0.0, H, (0.0, 0.0, 0.0, 1.0), "map"),  # wrong frame
        ]
        big = path(0, 10_000)
        too_long = path(0, 10_001)
        rss_before = rss_mb(c.procs["ik_service"].pid)
        i = 1
        for k in range(400 * SCALE):
            pub_pose.publish(stamped(i, *bad[k % 4]))
            sent[i] = "bad pose"
            i += 1
            if k % PATH_EVERY == 0:  # 40 paths: some of 10,000 poses, one too long, the rest short
                msg = big if k % BIG_EVERY == 0 else too_long if k == 50 else path(0, 50)
                msg.header.stamp.sec = i
                pub_path.publish(msg)
                sent[i] = f"path of {len(msg.poses)}"
                i += 1
            c.spin(0.002)
        c.wait(lambda: {s.goal_id.stamp.sec for s in status} >= set(sent), "a status per goal",
               detail=lambda: (sorted(set(sent) - {s.goal_id.stamp.sec for s in status})[:20],
                               len(status), diag),
               timeout=60.0 * SCALE)  # fmt: skip
        c.spin(1.0)
        first: dict[int, GoalStatus] = {}
        for s in status:
            first.setdefault(s.goal_id.stamp.sec, s)
        assert set(first) == set(sent)
        for i, what in sent.items():
            s = first[i]
            if what == "bad pose":
                assert s.status == GoalStatus.REJECTED, (i, s.text)
            elif what == "path of 10001":
                assert s.status == GoalStatus.REJECTED and "at most 10000" in s.text, s.text
        busy = sum(1 for s in first.values() if s.text.startswith("busy"))
        planned = sum(1 for s in first.values() if s.status == GoalStatus.ACTIVE)
        # (or taken from the queue and refused as planned too slowly: to start where a moving
        # stream had got to, or within the planner's 30 s, the planner process being the
        # lowest priority of the node: the right answers of a loaded machine)
        too_slow = ("not started: planned", "TimeoutError")
        slow = sum(1 for s in first.values() if s.text.startswith(too_slow))
        paths = [(i, first[i].status, first[i].text[:60]) for i, w in sent.items() if "path" in w]
        # the queue did take goals in, and they were planned
        assert planned + slow >= 1, (planned, slow, paths)
        # after the flood, a good goal is planned as usual
        pub_pose.publish(stamped(100_000, 0.005, 0.0, H, (0.0, 0.0, 0.0, 1.0), "hexa_base"))

        def after() -> list[GoalStatus]:
            return [s for s in status if s.goal_id.stamp.sec == 100_000]

        c.wait(
            lambda: any(s.status == GoalStatus.ACTIVE for s in after()),
            "the goal after the flood accepted",
            detail=lambda: [s.text for s in after()],
        )
        assert int(diag["goals_busy"]) == busy, (diag, busy)
        gaps = sorted(b - a for a, b in zip(setpoints, setpoints[1:], strict=False))
        rss = (rss_before, rss_mb(c.procs["ik_service"].pid))
        print(f"goal flood: RSS of ik_service and its planner {rss[0]:.1f} -> {rss[1]:.1f} MB")
        print(f"goal flood: {len(sent)} goals, {len(first)} answered ({planned} planned, "
              f"{busy} busy); setpoint gaps here p50 {gaps[len(gaps) // 2] * 1e3:.1f} ms, "
              f"p99 {gaps[int(0.99 * len(gaps))] * 1e3:.1f} ms; node period p99 "
              f"{diag['period_p99_us']} us, max {diag['period_max_us']} us, "
              f"missed {diag['missed_ticks']}")  # fmt: skip
        assert c.procs["ik_service"].poll() is None
