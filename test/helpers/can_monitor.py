"""Test helper process: a passive listener on a ``hexa_ipc`` channel that keeps every frame.

``can_monitor.py CHANNEL OUT.json``: prints "monitor: listening" once its socket is there, and
on SIGTERM/SIGINT takes what is still queued and writes ``[[id, data hex, stamp ns], ...]`` (the
senders' timestamps) to OUT.json. It is the test's own view of the bus: no code of the bridge's
recorder is involved.
"""

import json
import signal
import sys

from hexa_hil_bridge.ipc_bus import IpcBus

stop = False


def _stop(*_: object) -> None:
    global stop
    stop = True


def main() -> int:
    channel, out = sys.argv[1], sys.argv[2]
    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    bus = IpcBus(channel=channel)
    print("monitor: listening", flush=True)
    frames = []
    while not stop:
        frames.extend(bus.recv_raw(limit=4096, timeout=0.05))
    while batch := bus.recv_raw(limit=4096, timeout=0.0):
        frames.extend(batch)
    bus.shutdown()
    with open(out, "w") as f:
        json.dump([[arb, data.hex(), int(stamp * 1e9)] for stamp, arb, data, *_ in frames], f)
    print(f"monitor: {len(frames)} frames, {bus.dropped} dropped", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
