"""The feeder of ``bench.controller_loop``: setpoints and drive states at 500 Hz, until SIGINT.

``python -m bench.controller_feeder`` publishes the same JointState on /hexa/drive_setpoints
and /hexa/drive_states every 2 ms (absolute deadlines), so the controller under test has
fresh inputs every cycle.
"""

from __future__ import annotations

import time

import rclpy
from sensor_msgs.msg import JointState

from hexa_runtime.joints import JOINT_NAMES


def main() -> None:
    rclpy.init()
    node = rclpy.create_node("bench_feeder")
    setpoints = node.create_publisher(JointState, "/hexa/drive_setpoints", 10)
    states = node.create_publisher(JointState, "/hexa/drive_states", 10)
    m = JointState()
    m.name = list(JOINT_NAMES)
    m.position = [0.1 * i for i in range(6)]
    m.velocity = [0.0] * 6
    t0, k = time.monotonic(), 0
    try:
        while True:
            k += 1
            d = t0 + k * 0.002 - time.monotonic()
            if d > 0:
                time.sleep(d)
            setpoints.publish(m)
            states.publish(m)
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
