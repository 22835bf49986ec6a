"""The controller driven by an ordinary rclpy node, with its defaults and no hil_bridge.

The controller runs as its own process with its built-in parameters (``manage_bridge`` on, no
bridge running). This test is the "user's drive node": it publishes ``/hexa/drive_states`` and
``/hexa/drive_setpoints`` from a plain Python thread at 100 or 400 Hz, with a 30 ms gap every
half second (as a node that now and then calls a service), and calls ``/hexa/controller/enable``.
The answer must carry the outcome (ENABLED, and that no bridge was there), and the controller's
published states must follow the legal order while the states keep coming like this.

That the defaults tolerate those gaps is an outcome in time: it is checked on a simulated clock
(src/hexa_controller/test/test_feedback_gaps.py). Here the gaps are a Python thread's sleeps on
a shared machine, and a stall of this process makes a longer gap, which the controller must
fault on: so a FAULT is allowed here only as stale feedback, the right answer to a stall.
"""

from __future__ import annotations

import os
import sys
import threading
import time

import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile
from rosproc import session
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool

import hexa_kinematics as hk

DOMAIN_ID = 20 + (os.getpid() + 67) % 80
Q0 = list(hk.Geometry.default().home_angles)


@pytest.mark.parametrize("rate", [100.0, 400.0])
def test_an_ordinary_node_enables_and_holds_with_the_defaults(tmp_path, rate: float) -> None:  # type: ignore[no-untyped-def]
    cmd = [sys.executable, "-m", "hexa_controller.controller_node"]
    with session(tmp_path, {"controller": cmd}, DOMAIN_ID, "any_node_test") as c:
        node = c.node
        pub_state = node.create_publisher(JointState, "/hexa/drive_states", 10)
        pub_sp = node.create_publisher(JointState, "/hexa/drive_setpoints", 10)
        states: list[str] = []
        # (a history of 10: every change, also when two come between two spins of this client)
        latched = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(String, "/hexa/controller/state",
                                 lambda m: states.append(m.data), latched)  # fmt: skip
        stop = threading.Event()
        gaps: list[float] = []
        sent = [0]

        def drive() -> None:  # the user's node: states and setpoints, both at `rate`
            period, last, k = 1.0 / rate, time.monotonic(), 0
            while not stop.is_set():
                k += 1
                if k % int(rate / 2) == 0:
                    time.sleep(0.030)  # the occasional gap
                now = time.monotonic()
                gaps.append(now - last)
                last = now
                stamp = node.get_clock().now().to_msg()
                for pub, vel in ((pub_state, [0.0] * 6), (pub_sp, [0.0] * 6)):
                    m = JointState()
                    m.header.stamp = stamp
                    m.name = list(hk.JOINT_NAMES)
                    m.position, m.velocity = list(Q0), vel
                    pub.publish(m)
                sent[0] += 1
                time.sleep(max(0.0, period - (time.monotonic() - now)))

        thread = threading.Thread(target=drive, daemon=True)
        thread.start()
        try:
            c.wait(lambda: states and states[-1].startswith("DISABLED"), "the controller")
            c.spin(0.5)
            res = c.call(SetBool, "/hexa/controller/enable", SetBool.Request(data=True))
            assert res.success, res.message
            assert res.message.startswith("ENABLED") and "no hil_bridge" in res.message, res.message
            # the user's node goes on (with two of its gaps), the controller answering it
            n = sent[0]
            c.wait(lambda: sent[0] > n + rate, "a second more of the user's states")
            c.spin(0.1)  # the last state changes on their way
            names = [s.split(":")[0] for s in states]
            assert names[0] == "DISABLED" and "ENABLED" in names, states
            legal = {"DISABLED": {"ENABLING", "ENABLED"}, "ENABLING": {"ENABLED", "DISABLED"},
                     "ENABLED": {"FAULT"}, "FAULT": set()}  # fmt: skip
            assert all(b in legal[a] for a, b in zip(names, names[1:], strict=False)), states
            assert all("stale" in s for s in states if s.startswith("FAULT")), states
        finally:
            stop.set()
            thread.join(timeout=2.0)
        gaps.sort()
        assert gaps[-1] > 0.030, "the 30 ms gaps did happen"
        p50, worst = gaps[len(gaps) // 2] * 1e3, gaps[-1] * 1e3
        print(f"{rate:g} Hz: gaps p50 {p50:.1f} ms, max {worst:.1f} ms")
