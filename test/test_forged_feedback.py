"""Forged target frames on the bus do not corrupt the drive states (issue: hardening, 1).

hil_bridge and the C target (its own process) share a ``hexa_ipc`` channel with this test,
which puts 20,000 random frames on it at about 5,000 per second: random payloads on the
target's ids (feedback 0x200-0x205, status 0x280, effort 0x281) and on other ids, of random
length. The target stands still (not enabled, brake on), so its true drive states do not
change. What must hold: no drive state published during the flood carries a forged value
(position, velocity or effort); the bridge stays up and counts what it dropped; afterwards the
genuine feedback gives exactly the positions of before, and the boot count of the target's
status is the true one. The bridge drops a random frame that passes the CRC-8 (1 in 256) on its
counter (a feedback frame must be one ahead of the last on its axis, a status or effort frame is
taken only once the next continues its counter) or on the motion (docs/protocol.md,
"Plausibility"; the odds that one gets through are there too).

Live, this is the wiring: a flood from another sender on the real transport, between processes,
with the loop's own timing. The full flood of 100,000 frames (26 of them pass the CRC), checked
state by state, runs on the simulated clock in src/hexa_hil_bridge/test/test_bridge_lockstep.py,
where its 20 s take 3 s and no stall of a process can change what it sees.
"""

from __future__ import annotations

import math
import os
import random
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, QoSProfile
from rosproc import Client, session
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool

from hexa_hil_bridge.ipc_bus import IpcBus

HELPER = Path(__file__).resolve().parent / "helpers" / "bridge_with_sim.py"
DOMAIN_ID = 20 + (os.getpid() + 71) % 80
CHANNEL = f"hexa_forge_{os.getpid()}"
TARGET_IDS = (0x200, 0x201, 0x202, 0x203, 0x204, 0x205, 0x280, 0x281)
N_FRAMES, RATE = 20_000, 5_000.0


def flood(stop: threading.Event, sent: list[int], channel: str = CHANNEL) -> None:
    rng = random.Random(13)
    bus = IpcBus(channel=channel)
    try:
        start = time.monotonic()
        for k in range(N_FRAMES):
            if stop.is_set():
                break
            arb = rng.choice(TARGET_IDS) if rng.random() < 0.9 else rng.randrange(0x800)
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
            bus.send_raw(arb, data)
            sent[0] += 1
            ahead = start + (k + 1) / RATE - time.monotonic()
            if ahead > 0.0:
                time.sleep(ahead)
    finally:
        bus.shutdown()


def run_flood(c: Client, channel: str) -> int:
    """The flood on ``channel`` from a thread while this client spins; frames sent."""
    stop, sent = threading.Event(), [0]
    thread = threading.Thread(target=flood, args=(stop, sent, channel), daemon=True)
    thread.start()
    try:
        c.wait(lambda: not thread.is_alive(), "the flood", timeout=120.0, detail=lambda: sent[0])
    finally:
        stop.set()
        thread.join(timeout=5.0)
    return sent[0]


def watch(c: Client) -> tuple[list[JointState], dict[str, str]]:
    """The drive states this client receives, and the bridge's newest diagnostics values."""
    states: list[JointState] = []
    diag: dict[str, str] = {}

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == "hexa/hil_bridge":
                diag.clear()
                diag.update({kv.key: kv.value for kv in st.values})

    c.node.create_subscription(JointState, "/hexa/drive_states", states.append, 100)
    c.node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    return states, diag


def same(a: Sequence[float], b: Sequence[float]) -> bool:
    """Equal float sequences, NaN equal to NaN (efforts before the first report)."""
    return all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b, strict=True))


def flood_watching(
    c: Client, channel: str, states: list[JointState]
) -> tuple[list[float], list[float]]:
    """The flood, with the drive states received meanwhile: (the positions just before it,
    each state's largest deviation from them, rad). Checks every frame went out and the
    processes under test are still up."""
    before = list(states[-1].position)
    states.clear()
    assert run_flood(c, channel) == N_FRAMES
    c.check_alive()
    devs = [max(abs(a - b) for a, b in zip(st.position, before, strict=True)) for st in states]
    return before, devs


def test_a_flood_of_forged_frames_leaves_the_positions_as_they_were(tmp_path: Path) -> None:
    cmd = [sys.executable, str(HELPER), "--max-seconds", "120", "--channel", CHANNEL]
    with session(tmp_path, {"bridge+target": cmd}, DOMAIN_ID, "forged_feedback_test") as c:
        states, diag = watch(c)
        c.wait(lambda: len(states) > 50 and diag.get("target_boot_count") == "1", "the bridge",
               detail=lambda: diag)  # fmt: skip
        true = states[-1]
        before, devs = flood_watching(c, CHANNEL, states)
        # The target stands still: any published state off its drive states carried a forged
        # frame (one that passed the CRC, the counter and the plausibility checks).
        during = len(devs)
        forged = sum(
            d > 1e-9 or list(st.velocity) != list(true.velocity) or not same(st.effort, true.effort)
            for d, st in zip(devs, states, strict=True)
        )
        assert during > 100 and forged == 0, (forged, during)  # states flowed meanwhile
        c.spin(1.0)  # genuine frames only from here
        states.clear()
        c.wait(lambda: len(states) > 50, "drive states after the flood")
        after = [list(s.position) for s in states[-50:]]
        worst = max(abs(a - b) for q in after for a, b in zip(q, before, strict=True))
        assert worst < 1e-9, (
            f"positions moved {worst} rad (a turn is 6.28): {after[-1]} vs {before}"
        )
        diag.clear()
        c.wait(lambda: bool(diag), "the bridge's diagnostics")
        assert diag["target_boot_count"] == "1", diag
        # it saw the flood, and counted what it dropped (a read that found a backlog drops the
        # older frames undecoded: a stall of the bridge's process, counted too)
        keys = ("rx_malformed", "rx_implausible", "rx_counter_errors", "rx_backlog_dropped")
        assert sum(int(diag[k]) for k in keys) > N_FRAMES // 2, diag
        counted = {k: diag[k] for k in keys}
        print(f"flood: {N_FRAMES} frames; bridge counted {counted}; {forged} of {during} "
              "drive states published during the flood carried a forged value")  # fmt: skip


def test_a_flood_with_the_loop_enabled_ends_in_a_safe_stop(tmp_path: Path) -> None:
    """The same flood with the whole loop running and ENABLED (all_in_one: ik_service holding
    the pose, controller, hil_bridge, the C target in its own process): the bridge reports the
    flood (MALFORMED_BURST, the frames counted) and stops commanding, the board brakes (leaves
    ENABLED), no forged frame shows in a drive state (the platform holds still), nothing
    crashes, and the positions afterwards are those of before."""
    channel = f"hexa_forge_loop_{os.getpid()}"
    cmd = [sys.executable, "-m", "hexa_bringup.all_in_one", "--channel", channel,
           "--nodes", "ik_service,controller,hil_bridge,target_sim"]  # fmt: skip
    with session(tmp_path, {"all_in_one": cmd}, DOMAIN_ID + 1, "forged_loop_test") as c:
        states, diag = watch(c)
        controller: list[str] = []
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        c.node.create_subscription(String, "/hexa/controller/state",
                                   lambda m: controller.append(m.data), latched)  # fmt: skip
        c.wait(lambda: len(states) > 50 and controller, "the loop", timeout=60.0)
        res = c.call(SetBool, "/hexa/controller/enable", SetBool.Request(data=True))
        assert res.success, res.message
        # (the controller's every change, not a diagnostics sample: ENABLED can be brief)
        c.wait(lambda: any(s.startswith("ENABLED") for s in controller), "the loop ENABLED",
               detail=lambda: (controller, diag))  # fmt: skip
        before, devs = flood_watching(c, channel, states)
        # The platform held still (then braked): a forged value that got through would show as
        # a jump of a few mrad or more, or as a speed; the loop's own motion is far below both.
        during = len(devs)
        worst, jumped = max(devs), sum(d > 2e-3 for d in devs)
        fastest = max(abs(v) for st in states for v in st.velocity)
        assert during > 100 and jumped == 0 and fastest < 0.5, (during, jumped, worst, fastest)
        c.spin(1.0)
        diag.clear()
        c.wait(lambda: bool(diag), "the bridge's diagnostics")
        assert "MALFORMED_BURST" in diag["bridge_faults"], diag  # reported, and latched
        assert diag["commanding"] == "False" and diag["target_state"] != "ENABLED", diag
        assert int(diag["rx_malformed"]) + int(diag["rx_backlog_dropped"]) > N_FRAMES // 2, diag
        states.clear()
        c.wait(lambda: len(states) > 50, "drive states after the flood")
        after = max(
            abs(a - b) for st in states[-50:] for a, b in zip(st.position, before, strict=True)
        )
        assert after < 2e-3, after
        print(f"flood with the loop enabled: {during} states meanwhile, {jumped} off by more "
              f"than 2 mrad (worst {worst * 1e3:.3f} mrad, fastest {fastest:.3f} rad/s); "
              f"bridge {diag['bridge_faults']}, target "
              f"{diag['target_state']}, malformed {diag['rx_malformed']}")  # fmt: skip
