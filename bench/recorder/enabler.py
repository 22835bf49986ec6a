"""Enable the controller (and through it the target) as an operator would, then watch.

``python -m bench.recorder.enabler``: prints "enabled" once the controller and the bridge
report ENABLED on /diagnostics (retrying, since enabling gives up after 0.5 s without fresh
feedback), resets and enables again after a FAULT (an overloaded machine), and on SIGINT
prints one JSON line with the states seen since. bench.recorder's suite part runs it in
every configuration and does not count its CPU.
"""

from __future__ import annotations

import json
import signal
import time
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import SetBool, Trigger

NAMES = ("hexa/controller", "hexa/hil_bridge")


def main() -> None:
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop: list[int] = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    node = rclpy.create_node("bench_enabler")
    seen: dict[str, dict[str, int]] = {n: {} for n in NAMES}
    last: dict[str, str] = {}

    def on_diag(msg: Any) -> None:
        for s in msg.status:
            if s.name in seen:
                v = {kv.key: kv.value for kv in s.values}
                st = v.get("state", v.get("target_state", "?"))
                seen[s.name][st] = seen[s.name].get(st, 0) + 1
                last[s.name] = st

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    cli = node.create_client(SetBool, "/hexa/controller/enable")
    reset = node.create_client(Trigger, "/hexa/controller/reset")
    ex = SingleThreadedExecutor()
    ex.add_node(node)

    def spin(seconds: float) -> bool:
        end = time.monotonic() + seconds
        while time.monotonic() < end and not stop:
            ex.spin_once(timeout_sec=0.05)
            if all(last.get(n) == "ENABLED" for n in seen):
                return True
        return False

    answers: list[str] = []
    ok = False
    end = time.monotonic() + 30
    while not cli.service_is_ready() and time.monotonic() < end and not stop:
        ex.spin_once(timeout_sec=0.05)
    for _attempt in range(5):
        fut = cli.call_async(SetBool.Request(data=True))
        while not fut.done() and time.monotonic() < end and not stop:
            ex.spin_once(timeout_sec=0.05)
        answers.append(fut.result().message if fut.done() else "no answer")
        if spin(3.0):
            ok = True
            break
    print("enabled" if ok else f"not enabled: {answers} {last}", flush=True)
    for n in seen:
        seen[n].clear()
    recover: list[Any] = []
    recoveries = 0
    while not stop:
        ex.spin_once(timeout_sec=0.1)
        if recover and recover[-1].done():
            if len(recover) == 1:
                recover.append(cli.call_async(SetBool.Request(data=True)))
            else:
                recover.clear()
                last["hexa/controller"] = "?"  # until the next diagnostics
        elif not recover and last.get("hexa/controller") == "FAULT":
            recoveries += 1
            recover.append(reset.call_async(Trigger.Request()))
    states = {"states_in_window": seen, "last": last, "attempts": len(answers),
              "recoveries": recoveries}  # fmt: skip
    print(json.dumps(states), flush=True)
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
