"""How often a forged frame gets through the bridge's checks: the fuzz test's flood, many times.

Each flood is test/test_forged_feedback.py's frame mix (100,000 random frames at 5,000/s: 90 %
on the target's ids, random length and payload) interleaved with the genuine frames of the C
target standing still, fed to a BridgeCore in lockstep (no bus, no ROS: about a second a
flood). Counted per flood: drive states whose position or velocity differs from the target's
true ones, states with a forged effort, cycles where the target status shows a false boot count.

    python tools/forged_floods.py --floods 600            # docs/protocol.md, "Plausibility"
    python tools/forged_floods.py --floods 100 --acceleration 0
"""

from __future__ import annotations

import argparse
import math
import random
import time

from hexa_hil_bridge.bridge_core import BridgeConfig, BridgeCore
from hexa_hil_bridge.c_target import CFirmware

TARGET_IDS = (0x200, 0x201, 0x202, 0x203, 0x204, 0x205, 0x280, 0x281)
WARMUP = 200  # cycles of genuine frames only before the flood


def _differs(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return any(not (x == y or (math.isnan(x) and math.isnan(y))) for x, y in zip(a, b, strict=True))


def flood(seed: int, acceleration: float, n_frames: int = 100_000, rate: float = 5000.0) -> dict:
    """One flood; the counts of forged values that got through, and the bridge's counters."""
    rng = random.Random(seed)
    target = CFirmware()
    core = BridgeCore(BridgeConfig(max_drive_acceleration=acceleration, malformed_limit=100_000))
    core.activate()
    dt = target.dt
    truth = None
    out = {"states": 0, "forged_states": 0, "forged_efforts": 0, "false_boot": 0}
    sent, carry, k = 0, 0.0, 0
    while sent < n_frames:
        t = k * dt
        for arb, data in core.cycle(t):
            target.receive(arb, data)
        frames = target.step()
        if k > WARMUP:
            carry += rate * dt
            while carry >= 1.0 and sent < n_frames:
                carry -= 1.0
                sent += 1
                arb = rng.choice(TARGET_IDS) if rng.random() < 0.9 else rng.randrange(0x800)
                frames.append((arb, bytes(rng.randrange(256) for _ in range(rng.randrange(9)))))
            rng.shuffle(frames)
        for arb, data in frames:
            state = core.on_frame(arb, data, t)
            if state is None:
                continue
            if k == WARMUP:
                truth = state
            elif truth is not None:
                out["states"] += 1
                moved = _differs(state.positions, truth.positions)
                out["forged_states"] += moved or _differs(state.velocities, truth.velocities)
                out["forged_efforts"] += _differs(state.efforts, truth.efforts)
        status = core.target_status
        out["false_boot"] += truth is not None and status is not None and status.boot_count != 1
        k += 1
    st = core.stats
    out.update(crc=st.rx_malformed, counter=st.rx_counter_errors, implausible=st.rx_implausible)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--floods", type=int, default=50)
    default = BridgeConfig().max_drive_acceleration
    ap.add_argument("--acceleration", type=float, default=default,
                    help="BridgeConfig.max_drive_acceleration, rad/s² (0: check off)")  # fmt: skip
    ap.add_argument("--seed", type=int, default=0, help="the first flood's seed")
    args = ap.parse_args()
    start = time.monotonic()
    hit = {"forged_states": 0, "forged_efforts": 0, "false_boot": 0}
    states = 0
    for seed in range(args.seed, args.seed + args.floods):
        r = flood(seed, args.acceleration)
        states += r["states"]
        for key in hit:
            hit[key] += r[key] > 0
        if any(r[key] for key in hit):
            print(f"flood {seed}: {r}", flush=True)
    print(f"{args.floods} floods ({states} drive states, max_drive_acceleration "
          f"{args.acceleration:g} rad/s²), floods with a forged position/velocity: "
          f"{hit['forged_states']}, effort: {hit['forged_efforts']}, boot count: "
          f"{hit['false_boot']}; {time.monotonic() - start:.0f} s")  # fmt: skip


if __name__ == "__main__":
    main()
