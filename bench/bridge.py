"""Bridge benchmark: ``python -m bench.bridge`` (a command, not a timed test).

On a python-can ``virtual`` bus in one process, a sender thread offers feedback frames (sets of
the six TARGET_FB frames, as the target sends them every cycle) at increasing rates to the real
``hil_bridge`` node, and a subscriber node in the same process receives ``/hexa/drive_states``.

Measured per offered rate:
- loss: frames sent vs frames the bridge counted, and complete sets vs JointStates received;
- latency from the CAN frame that completes a set (its bus timestamp) to the JointState in the
  subscriber's callback, p50/p99/max (an upper bound of "received -> published");
- the reference in the same run: a bare python-can Notifier listener on the same bus and rate
  (frames counted, bus timestamp -> callback latency), so the ratio shows what the bridge adds.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any

import can

from bench.common import print_header, write_json
from hexa_hil_bridge import protocol as p


def _sets(n: int) -> list[list[can.Message]]:
    out = []
    for k in range(n):
        c = k & 0xF
        out.append(
            [
                can.Message(
                    arbitration_id=a,
                    data=p.encode(p.Feedback(i, c, p.AxisFlag(0), (k * 97 + i) % 100000, 0.0))[1],
                    is_extended_id=False,
                )
                for i, a in enumerate(p.ID_FEEDBACK)
            ]
        )
    return out


def _offer(bus: can.BusABC, frames_per_s: float, seconds: float) -> tuple[int, int]:
    """Send feedback sets at ``frames_per_s`` from absolute deadlines; returns (frames, sets)."""
    period = 6.0 / frames_per_s
    n = max(1, int(seconds / period))
    sets = _sets(16)
    t0 = time.monotonic()
    sent = 0
    for k in range(n):
        deadline = t0 + k * period
        d = deadline - time.monotonic()
        if d > 0:
            time.sleep(d)
        for m in sets[k % 16]:
            bus.send(m)
            sent += 1
    return sent, n


def _pct(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    s = sorted(values)
    return s[min(len(s) - 1, int(q / 100.0 * len(s)))]


def reference(rate: float, seconds: float, channel: str) -> dict[str, Any]:
    """A bare Notifier listener: frames counted and bus-timestamp -> callback latency."""
    rx = can.Bus(interface="virtual", channel=channel)
    tx = can.Bus(interface="virtual", channel=channel)
    lat: list[float] = []
    count = [0]

    def on_msg(msg: can.Message) -> None:
        count[0] += 1
        if msg.arbitration_id == p.ID_FEEDBACK[-1]:
            lat.append(time.time() - msg.timestamp)

    notifier = can.Notifier(rx, [on_msg], timeout=0.05)
    try:
        sent, _ = _offer(tx, rate, seconds)
        time.sleep(0.2)
    finally:
        notifier.stop()
        rx.shutdown()
        tx.shutdown()
    return {
        "sent": sent,
        "received": count[0],
        "lat_p50_us": _pct(lat, 50) * 1e6,
        "lat_p99_us": _pct(lat, 99) * 1e6,
    }


def bridge(rate: float, seconds: float, channel: str) -> dict[str, Any]:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from hexa_hil_bridge.hil_bridge_node import HilBridgeNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = HilBridgeNode(
        context=ctx,
        parameter_overrides=[
            Parameter("interface", value="virtual"),
            Parameter("channel", value=channel),
            # The offered sets are not a real target: no silent/reboot faults from the test feed.
            Parameter("silent_cycles", value=1000),
        ],
    )
    sub_node = rclpy.create_node("bench_bridge_subscriber", context=ctx)
    lat: list[float] = []
    got = [0]

    def on_state(msg: JointState) -> None:
        got[0] += 1
        st = msg.header.stamp
        lat.append(time.time() - (st.sec + st.nanosec * 1e-9))

    sub_node.create_subscription(JointState, "/hexa/drive_states", on_state, 1000)
    # Time from the CAN frame that completes a set (its bus timestamp) to publish() returning.
    pub_lat: list[float] = []
    publish = node._publish_state

    def timed_publish(state: Any, can_time: float) -> None:
        publish(state, can_time)
        pub_lat.append(time.time() - can_time)

    node._publish_state = timed_publish  # type: ignore[method-assign]
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(sub_node)
    node.trigger_configure()
    node.trigger_activate()
    tx = can.Bus(interface="virtual", channel=channel)
    result: dict[str, Any] = {}

    def sender() -> None:
        time.sleep(0.5)  # let discovery between the two nodes settle
        result["sent"], result["sets"] = _offer(tx, rate, seconds)

    th = threading.Thread(target=sender)
    th.start()
    try:
        while th.is_alive():
            ex.spin_once(timeout_sec=0.005)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.005)
        core = node.core
        assert core is not None
        result.update(
            bridge_rx=core.stats.rx_frames,
            published=core.stats.states_published,
            received=got[0],
            pub_p50_us=_pct(pub_lat, 50) * 1e6,
            pub_p99_us=_pct(pub_lat, 99) * 1e6,
            lat_p50_us=_pct(lat, 50) * 1e6,
            lat_p99_us=_pct(lat, 99) * 1e6,
            handler_errors=node.runner.handler_errors if node.runner else -1,
        )
    finally:
        node._teardown()
        tx.shutdown()
        ex.shutdown()
        node.destroy_node()
        sub_node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench.bridge", description=__doc__)
    ap.add_argument("--seconds", type=float, default=3.0, help="per offered rate")
    ap.add_argument("--rates", default="1000,2000,4000,8000", help="offered frames/s, comma list")
    ap.add_argument("--json", type=Path, help="also write the results here")
    args = ap.parse_args(argv)
    from hexa_runtime.dds import use_loopback

    use_loopback()  # DDS on this machine only
    rows = []
    ok_all = True
    print_header("hil_bridge (python-can virtual bus, one process)")
    print(
        f"{'offered/s':>9} {'sent':>7} {'bridge rx':>9} {'loss':>5} {'sets':>6} {'states rx':>9} "
        f"{'publish p50/p99 us':>19} {'subscriber p50/p99 us':>22} | reference p50/p99 us, rx"
    )
    for i, rate in enumerate(float(r) for r in args.rates.split(",")):
        ref = reference(rate, args.seconds, f"bench_ref_{os.getpid()}_{i}")
        b = bridge(rate, args.seconds, f"bench_bridge_{os.getpid()}_{i}")
        loss = b["sent"] - b["bridge_rx"]
        ok = loss == 0 and b["published"] == b["sets"] and ref["received"] == ref["sent"]
        ok_all &= ok
        pub = f"{b['pub_p50_us']:.0f}/{b['pub_p99_us']:.0f}"
        sub = f"{b['lat_p50_us']:.0f}/{b['lat_p99_us']:.0f}"
        print(
            f"{rate:9.0f} {b['sent']:7d} {b['bridge_rx']:9d} {loss:5d} {b['sets']:6d} "
            f"{b['received']:9d} {pub:>19} {sub:>22} | "
            f"{ref['lat_p50_us']:.0f}/{ref['lat_p99_us']:.0f}, {ref['received']}/{ref['sent']}"
        )
        rows.append({"offered_frames_per_s": rate, "bridge": b, "reference": ref, "ok": ok})
    print(
        f"zero loss at every rate: {ok_all}  (JointStates received by the subscriber may lag "
        "the published count when DDS drops under load; the bridge's own count is 'published')"
    )
    if args.json:
        write_json(args.json, rows)
    return 0 if ok_all else 1


if __name__ == "__main__":
    sys.exit(main())
