"""The demo's driver node: what a user's node does over DDS (goals, enable, statuses)."""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from typing import Any

from .scenario import Step


def make_driver(steps: Sequence[Step]) -> Any:
    """The driver node (built here so this module imports without rclpy)."""
    from actionlib_msgs.msg import GoalStatus
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path as PathMsg
    from rclpy.node import Node
    from std_srvs.srv import SetBool, Trigger

    class DemoDriver(Node):
        def __init__(self) -> None:
            super().__init__("demo_driver")
            self.lock = threading.Condition()
            self.statuses: list[tuple[float, str, int, str]] = []
            self.watch = False  # set once enabled: any later non-ENABLED state is recorded
            self.left_enabled: list[str] = []
            self.diag: dict[str, dict[str, str]] = {}
            self.pub_pose = self.create_publisher(PoseStamped, "/hexa/goal_pose", 10)
            self.pub_path = self.create_publisher(PathMsg, "/hexa/goal_path", 10)
            self.pub_traj = self.create_publisher(PathMsg, "/hexa/goal_trajectory", 10)
            self.create_subscription(GoalStatus, "/hexa/goal_status", self._on_status, 50)
            self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)
            from rclpy.action import ActionClient

            from hexa_msgs_py.action import MoveToPose

            self.move = ActionClient(self, MoveToPose, "/hexa/move_to_pose")
            self.enable_client = self.create_client(SetBool, "/hexa/controller/enable")
            self.reset_client = self.create_client(Trigger, "/hexa/controller/reset")
            self.diag_message: dict[str, str] = {}

        def _on_status(self, m: Any) -> None:
            with self.lock:
                self.statuses.append((time.monotonic(), m.goal_id.id, int(m.status), m.text))
                self.lock.notify_all()

        @property
        def feedback(self) -> int:
            """Drive states the bridge has published (from its diagnostics)."""
            try:
                return int(self.diag.get("hexa/hil_bridge", {}).get("states_published", 0))
            except ValueError:
                return 0

        def _on_diag(self, m: Any) -> None:
            for s in m.status:
                self.diag[s.name] = {kv.key: kv.value for kv in s.values}
                self.diag_message[s.name] = s.message
                if s.name == "hexa/controller" and self.watch:
                    state = self.diag[s.name].get("state", "")
                    if state != "ENABLED" and (
                        not self.left_enabled or self.left_enabled[-1] != s.message
                    ):
                        self.left_enabled.append(s.message)

        def publish_goal(self, step: Step) -> None:
            def pose_msg(w: Any, frame: str = "hexa_base") -> Any:
                ps = PoseStamped()
                ps.header.frame_id = frame
                sec, nsec = divmod(int(round(w.t * 1e9)), 1_000_000_000)
                ps.header.stamp.sec, ps.header.stamp.nanosec = sec, nsec
                p, q = ps.pose.position, ps.pose.orientation
                p.x, p.y, p.z = w.position
                q.x, q.y, q.z, q.w = w.orientation
                return ps

            if step.kind == "pose":
                msg = pose_msg(step.poses[0])
                msg.header.stamp.sec = msg.header.stamp.nanosec = 0
                self.pub_pose.publish(msg)
                return
            path = PathMsg()
            path.header.frame_id = "hexa_base"  # stamp 0: pose stamps are s after receipt
            path.poses = [pose_msg(w) for w in step.poses]
            (self.pub_path if step.kind == "path" else self.pub_traj).publish(path)

        def wait_status(self, start: int, codes: set[int], timeout: float) -> tuple | None:
            """The first goal status at index >= start with a code in ``codes``."""
            end = time.monotonic() + timeout
            with self.lock:
                while True:
                    for s in self.statuses[start:]:
                        if s[2] in codes:
                            return s
                    left = end - time.monotonic()
                    if left <= 0:
                        return None
                    self.lock.wait(left)

    return DemoDriver()
