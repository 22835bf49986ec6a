"""Test helper process: serves /hexa/solve_ik (hexa_msgs_py/SolveIK) with hexa_kinematics.inverse.

Started by test/test_solve_ik_dds.py with its own ROS_DOMAIN_ID, localhost-only discovery and a
temporary ROS_LOG_DIR. Exits on SIGINT/SIGTERM, or by itself after --max-seconds.
"""

import argparse
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from hexa_kinematics import Geometry, Pose, UnreachableError, condition_number, inverse
from hexa_msgs_py.srv import SolveIK
from hexa_runtime.dds import use_loopback

SERVICE = "/hexa/solve_ik"


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--max-seconds", type=float, default=60.0)
    args = parser.parse_args()

    geometry = Geometry.default()
    use_loopback()
    rclpy.init()
    node = rclpy.create_node("solve_ik_test_server")

    def handle(request: SolveIK.Request, response: SolveIK.Response) -> SolveIK.Response:
        p, o = request.pose.position, request.pose.orientation
        reference = list(request.reference) or None
        try:
            pose = Pose(position=(p.x, p.y, p.z), quaternion=(o.x, o.y, o.z, o.w))
            positions = inverse(geometry, pose, reference=reference)
        except (UnreachableError, ValueError) as exc:
            response.success = False
            response.message = str(exc) or type(exc).__name__
            return response
        response.success = True
        response.positions = [float(q) for q in positions]
        response.condition_number = condition_number(geometry, pose, positions)
        return response

    node.create_service(SolveIK, SERVICE, handle)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    print("solve_ik_server: ready", flush=True)
    deadline = time.monotonic() + args.max_seconds
    try:
        while rclpy.ok() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
