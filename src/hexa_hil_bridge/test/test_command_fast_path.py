"""The compiled command encoder (_fastbridge.encode_commands) against the codec's reference.

Both command frames of a cycle from six efforts must be what two ``encode_command`` calls give,
byte for byte, ties of the rounding included; where the reference raises, the compiled one must
decline (None), so the caller runs the reference and the error is the reference's.
"""

from __future__ import annotations

import importlib
import math
import random
from typing import Any

import pytest

from hexa_hil_bridge import bridge_core
from hexa_hil_bridge import protocol as p
from hexa_runtime.compiled import required

# (not built: skipped, or an ImportError under HEXA_REQUIRE_COMPILED=1, as in make test)
fast = (
    importlib.import_module("hexa_hil_bridge._fastbridge")
    if required()
    else pytest.importorskip("hexa_hil_bridge._fastbridge", reason="the extension is not built")
)


def _reference(counter: Any, efforts: Any) -> Any:
    try:
        return (
            p.encode_command(0, counter, efforts[0:3]),
            p.encode_command(1, counter, efforts[3:6]),
        )
    except p.ProtocolError:
        return None


def _values(rng: random.Random) -> list[Any]:
    k = rng.randrange(-32770, 32770)
    return [
        rng.uniform(-30.0, 30.0),
        k * 0.001,
        k * 0.001 + 0.0005,  # a tie (or the float next to one)
        (k + 0.5) / 1000.0,
        rng.choice([32.767, -32.768, 32.7675, -32.7685, 32.768, -32.769, 0.0, -0.0]),
        rng.choice([math.nan, math.inf, -math.inf, 1e300, 5e-324]),
        rng.randrange(-40, 40),  # ints
    ]


@pytest.mark.parametrize("seed", range(4))
def test_the_compiled_commands_are_the_reference_frames(seed: int) -> None:
    rng = random.Random(seed)
    taken = declined = 0
    for _ in range(20_000):
        pool = _values(rng)
        efforts = tuple(
            rng.choice(pool[:5]) if rng.random() < 0.97 else rng.choice(pool) for _ in range(6)
        )
        counter = rng.randrange(16) if rng.random() < 0.98 else rng.choice([-1, 16, 2.0, None])
        want = _reference(counter, efforts)
        got = fast.encode_commands(counter, efforts)
        assert got == want, (counter, efforts)
        taken += got is not None
        declined += got is None
    assert taken > 10_000 and declined > 100


def test_not_six_efforts_are_declined() -> None:
    assert fast.encode_commands(1, (0.0,) * 5) is None
    assert fast.encode_commands(1, [0.0] * 6) is None  # a list: the caller's reference path
    assert fast.encode_commands(1, ("x",) * 6) is None


def test_the_core_uses_it_unless_asked_not_to(monkeypatch: pytest.MonkeyPatch) -> None:
    assert bridge_core.BridgeCore()._encode_commands is fast.encode_commands
    monkeypatch.setenv("HEXA_BRIDGE_PURE", "1")
    assert bridge_core.BridgeCore()._encode_commands is None
