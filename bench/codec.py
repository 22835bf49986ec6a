"""Benchmark of the CAN codec: fast path vs cantools, per message type, in one run.

    python -m bench.codec [--seconds 0.3]

Prints encodes/s and decodes/s of ``encode``/``decode`` and ``encode_cantools``/
``decode_cantools`` for every message type, and their ratios. The column "bare cantools" is
cantools' own ``Message.encode``/``decode`` of a ready signal dict (no CRC, no range checks, no
dataclass), the floor of any cantools-based codec.

Then the bridge's feedback path: the C target's genuine feedback frames (its drives moving
under random torques, 15,000 frames) through ``FeedbackAxes.take`` and through
``BridgeCore.on_frame``, with the compiled class (``_fastbridge``) and with the Python
reference, best of 3 passes: µs per frame and the ratio.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

from bench.common import print_header
from hexa_hil_bridge import feedback
from hexa_hil_bridge import protocol as P
from hexa_hil_bridge.protocol import cantools_ref as PC

SAMPLES: dict[str, P.Message] = {
    "Heartbeat": P.Heartbeat(7, P.Mode.ENABLE),
    "Command": P.Command(0, 3, (1.234, -5.678, 0.5)),
    "Feedback": P.Feedback(2, 9, P.AxisFlag.ENABLED, P.wrap_position(-1234567), 3.141),
    "Status": P.Status(1, P.State.ENABLED, P.Fault.REBOOTED, 2, 0, 0, 17),
    "Effort": P.Effort(4, (1.0, -2.5, 3.1, 0.0, -12.8, 12.7)),
}


def rate(fn: Callable[[], object], seconds: float) -> float:
    """Calls per second of ``fn`` (best of 3 timed batches of about ``seconds`` / 3 each)."""
    n = 1
    while True:  # calibrate a batch size
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        dt = time.perf_counter() - t0
        if dt > 0.02:
            break
        n *= 4
    batch = max(1, int(n * (seconds / 3) / dt))
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(batch):
            fn()
        best = min(best, time.perf_counter() - t0)
    return batch / best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="hexa CAN codec benchmark")
    parser.add_argument("--seconds", type=float, default=0.3, help="time per measurement")
    args = parser.parse_args(argv)
    print_header("CAN codec")
    db = P.load_database()  # load the DBC outside the timing
    header = (
        f"{'message':10s} {'op':6s} {'fast /s':>12s} {'cantools /s':>12s} {'ratio':>7s}"
        f" {'bare cantools /s':>17s} {'ratio':>7s}"
    )
    print(header)
    print("-" * len(header))
    for name, msg in SAMPLES.items():
        frame_id, data = P.encode(msg)
        assert (frame_id, data) == PC.encode_cantools(msg)
        message = db.get_message_by_frame_id(frame_id)
        signals = message.decode(data, decode_choices=False)
        for op, fast, slow, bare in (
            (
                "encode",
                lambda m=msg: P.encode(m),
                lambda m=msg: PC.encode_cantools(m),
                lambda s=signals, mm=message: mm.encode(s),
            ),
            (
                "decode",
                lambda i=frame_id, d=data: P.decode(i, d),
                lambda i=frame_id, d=data: PC.decode_cantools(i, d),
                lambda d=data, mm=message: mm.decode(d),
            ),
        ):
            rf, rs, rb = (rate(f, args.seconds) for f in (fast, slow, bare))
            print(
                f"{name:10s} {op:6s} {rf:12,.0f} {rs:12,.0f} {rf / rs:6.1f}x"
                f" {rb:17,.0f} {rf / rb:6.1f}x"
            )
    feedback_path()
    return 0


def _feedback_stream(cycles: int = 3000) -> list[tuple[float, int, bytes]]:
    """(time, id, data) of the C target's feedback frames, enabled, under random torques."""
    import random

    from hexa_hil_bridge.bridge_core import BridgeConfig, BridgeCore
    from hexa_hil_bridge.c_target import CFirmware

    rng = random.Random(1)
    target, core = CFirmware(), BridgeCore(BridgeConfig())
    core.activate()
    out: list[tuple[float, int, bytes]] = []
    efforts = [0.0] * 6
    for k in range(cycles):
        t = k * target.dt
        if k == 80:
            core.request_mode(P.Mode.ENABLE)
        if k % 25 == 0:
            efforts = [rng.uniform(-9.0, 9.0) for _ in range(6)]
        core.set_command(efforts, t)
        for arb, data in core.cycle(t):
            target.receive(arb, data)
        for arb, data in target.step():
            core.on_frame(arb, data, t)
            if 0x200 <= arb <= 0x205 and k > 500:
                out.append((t, arb, data))
    return out


def feedback_path() -> None:
    from hexa_hil_bridge.bridge_core import BridgeConfig, BridgeCore

    stream = _feedback_stream()
    cfg = BridgeConfig()
    args = (cfg.cycle_hz, cfg.max_drive_speed, cfg.max_drive_acceleration)

    def per_frame(make: Callable[[], Callable[[int, bytes, float], object]]) -> float:
        best = float("inf")
        for _ in range(3):  # a fresh state each pass: the counters must continue
            take = make()
            t0 = time.perf_counter()
            for t, arb, data in stream:
                take(arb, data, t)
            best = min(best, time.perf_counter() - t0)
        return best / len(stream) * 1e6

    def axes(cls: Callable[..., object]) -> Callable[[int, bytes, float], object]:
        take = cls(*args).take  # type: ignore[attr-defined]
        return lambda arb, data, t: take(arb - 0x200, data, t)

    def core(pure: bool) -> Callable[[int, bytes, float], object]:
        c = BridgeCore(cfg)
        if pure:
            c._fb = feedback.FeedbackAxes(*args)  # the reference, as HEXA_BRIDGE_PURE=1 gives
        c.activate()
        return c.on_frame

    compiled = feedback.make_feedback_axes(*args)
    print(f"\nfeedback path, {len(stream):,} genuine frames, µs per frame (best of 3 passes)")
    if isinstance(compiled, feedback.FeedbackAxes):
        print("  the compiled class is not built (or HEXA_BRIDGE_PURE=1): Python only")
        only = per_frame(lambda: axes(feedback.FeedbackAxes))
        print(f"  FeedbackAxes.take      Python {only:.2f}")
        return
    for name, fast, ref in (
        ("FeedbackAxes.take", lambda: axes(type(compiled)), lambda: axes(feedback.FeedbackAxes)),
        ("BridgeCore.on_frame", lambda: core(False), lambda: core(True)),
    ):
        f, r = per_frame(fast), per_frame(ref)
        print(f"  {name:22s} C {f:6.2f}   Python {r:6.2f}   {r / f:5.1f}x")


if __name__ == "__main__":
    raise SystemExit(main())
