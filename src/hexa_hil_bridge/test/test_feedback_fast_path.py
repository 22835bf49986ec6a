"""The compiled feedback path (_fastbridge) against its reference (hexa_hil_bridge.feedback).

Both are fed the same frames: the C target's genuine feedback while its drives move under random
torques, with frames lost, repeated, swapped, delayed past the stale limit, forged at random
and forged with a valid CRC (so the counter and plausibility rules decide), and with resyncs
and dropped-backlog notices in between. After every frame the result code, positions,
velocities, flag bits and the pending mask must be the same, bit for bit.
"""

from __future__ import annotations

import importlib
import math
import random
import struct

import pytest

from hexa_hil_bridge import feedback
from hexa_hil_bridge import protocol as p
from hexa_hil_bridge.bridge_core import BridgeConfig, BridgeCore
from hexa_hil_bridge.c_target import CFirmware
from hexa_runtime.compiled import required

# (not built: skipped, or an ImportError under HEXA_REQUIRE_COMPILED=1, as in make test)
fast = (
    importlib.import_module("hexa_hil_bridge._fastbridge")
    if required()
    else pytest.importorskip("hexa_hil_bridge._fastbridge", reason="the extension is not built")
)


def _bits(values: tuple[float, ...] | list[float]) -> tuple[bytes, ...]:
    return tuple(struct.pack("<d", v) for v in values)  # NaN == NaN, -0.0 != 0.0


def _same(ref: feedback.FeedbackAxes, c: object) -> None:
    assert _bits(ref.positions) == _bits(c.positions)  # type: ignore[attr-defined]
    assert _bits(ref.velocities) == _bits(c.velocities)  # type: ignore[attr-defined]
    assert tuple(ref.flag_bits) == c.flag_bits  # type: ignore[attr-defined]
    assert ref.fresh == c.fresh  # type: ignore[attr-defined]


def _with_crc(arb: int, body: bytes) -> bytes:
    return bytes([p.frame_crc(arb, body)]) + body


def _target_frames(seed: int, cycles: int) -> list[tuple[float, list[tuple[int, bytes]]]]:
    """(time, feedback frames) per cycle of the C target, enabled, under random torques."""
    rng = random.Random(seed)
    target = CFirmware()
    core = BridgeCore(BridgeConfig())
    core.activate()
    dt = target.dt
    out = []
    efforts = [0.0] * 6
    for k in range(cycles):
        t = k * dt
        if k == 80:
            core.request_mode(p.Mode.ENABLE)
        if k % 25 == 0:
            efforts = [rng.choice((-1.0, 1.0)) * rng.uniform(0.0, 9.0) for _ in range(6)]
        core.set_command(efforts, t)
        for arb, data in core.cycle(t):
            target.receive(arb, data)
        frames = target.step()
        for arb, data in frames:
            core.on_frame(arb, data, t)
        out.append((t, [(a, d) for a, d in frames if 0x200 <= a <= 0x205]))
    return out


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_compiled_path_takes_every_frame_as_the_reference_does(seed: int) -> None:
    rng = random.Random(100 + seed)
    cfg = BridgeConfig()
    args = (cfg.cycle_hz, cfg.max_drive_speed, cfg.max_drive_acceleration)
    ref, c = feedback.FeedbackAxes(*args), fast.FeedbackAxes(*args)
    codes: dict[int, int] = {}
    moved = 0.0
    shift = 0.0  # s added to the stamps after an outage
    last: tuple[int, bytes] | None = None
    for t, frames in _target_frames(seed, 3000):
        if rng.random() < 0.01:
            shift += rng.choice((0.01, 0.03, 0.2))  # beyond the 8-cycle stale limit
        if rng.random() < 0.1:
            rng.shuffle(frames)
        stream: list[tuple[int, bytes]] = []
        for arb, data in frames:
            r = rng.random()
            if r < 0.05:
                continue  # lost
            stream.append((arb, data))
            if r > 0.97 and last is not None:
                stream.append(last)  # an old frame again
            last = (arb, data)
        for _ in range(rng.choice((0, 0, 0, 1, 3))):
            arb = 0x200 + rng.randrange(6)
            body = bytes(rng.randrange(256) for _ in range(5))
            stream.append((arb, _with_crc(arb, body) if rng.random() < 0.7 else b"\0" + body))
        for arb, data in stream:
            stamp = t + shift + rng.uniform(0.0, 0.0015)
            a = ref.take(arb - 0x200, data, stamp)
            b = c.take(arb - 0x200, data, stamp)
            assert a == b, (t, arb, data.hex())
            codes[a] = codes.get(a, 0) + 1
            _same(ref, c)
        if rng.random() < 0.005:
            ref.resync()
            c.resync()
        if rng.random() < 0.01:
            ref.forget_counters()
            c.forget_counters()
        _same(ref, c)
        moved = max(moved, max((abs(q) for q in ref.positions if not math.isnan(q)), default=0))
    # every path was exercised, and the drives really moved
    assert all(codes.get(k, 0) > 0 for k in range(6)), codes
    assert moved > 1.0


def test_take_fields_agrees_on_random_fields() -> None:
    rng = random.Random(7)
    ref, c = feedback.FeedbackAxes(500.0, 50.0, 1000.0), fast.FeedbackAxes(500.0, 50.0, 1000.0)
    wire = [rng.randrange(1 << 20) for _ in range(6)]
    counter = [0] * 6
    for k in range(20000):
        a = rng.randrange(6)
        if rng.random() < 0.8:  # a plausible continuation, else anything
            counter[a] = (counter[a] + 1) & 0xF
            wire[a] = (wire[a] + rng.randrange(-40, 41)) & 0xFFFFF
            v = rng.randrange(-40, 41) / 128.0
        else:
            counter[a] = rng.randrange(16)
            wire[a] = rng.randrange(1 << 20)
            v = rng.randrange(-2048, 2048) / 128.0
        fields = (a, counter[a], rng.randrange(16), wire[a], v, k * 0.0004)
        assert ref.take_fields(*fields) == c.take_fields(*fields)
        _same(ref, c)


def test_bad_arguments_are_refused_with_the_rule() -> None:
    c = fast.FeedbackAxes(500.0, 50.0, 1000.0)
    with pytest.raises(ValueError, match="axis must be 0..5"):
        c.take(6, bytes(6), 0.0)
    with pytest.raises(ValueError, match="6 bytes"):
        c.take(0, bytes(5), 0.0)
    with pytest.raises(TypeError, match="bytes or bytearray"):
        c.take(0, memoryview(bytes(6)), 0.0)
    with pytest.raises(TypeError):
        c.take_fields(0, "1", 0, 0, 0.0, 0.0)
    ref = feedback.FeedbackAxes(500.0, 50.0, 1000.0)
    for fields in ((0, 17, 20, (1 << 20) + 5, 0.0, 0.0), (0, 18, 0, 6, 0.0, 0.002)):
        assert ref.take_fields(*fields) == c.take_fields(*fields)  # modulo their widths
        _same(ref, c)
    assert c.positions[0] == ref.positions[0] == 6 * 2 * math.pi / (1 << 20)
    with pytest.raises(ValueError, match="max_drive_acceleration >= 0"):
        fast.FeedbackAxes(500.0, 50.0, -1.0)
    assert c.take(0, bytes(6), 0.0) == feedback.CRC  # all zeros: not the CRC of the frame


def test_the_bridge_uses_the_compiled_path_unless_told_not_to(monkeypatch) -> None:
    assert isinstance(feedback.make_feedback_axes(500.0, 50.0, 1000.0), fast.FeedbackAxes)
    monkeypatch.setenv("HEXA_BRIDGE_PURE", "1")
    assert isinstance(feedback.make_feedback_axes(500.0, 50.0, 1000.0), feedback.FeedbackAxes)
