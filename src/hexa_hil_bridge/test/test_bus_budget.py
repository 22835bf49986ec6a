"""Bus budget from the DBC (worst-case bit stuffing), and docs/protocol.md is up to date."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

from hexa_hil_bridge import protocol as P

REPO = Path(__file__).resolve().parents[3]
GOAL = 0.50


def worst_case_bits(dlc: int) -> int:
    """The spec's formula: 8·n + 47 + floor((34 + 8·n − 1)/4), 11-bit id, incl. 3-bit IFS."""
    return 8 * dlc + 47 + (34 + 8 * dlc - 1) // 4


def bus_load() -> tuple[float, list[tuple[str, int, int, float]]]:
    """Worst-case load (fraction of the bitrate) from the DBC's lengths, periods, Baudrate."""
    db = P.load_database()
    baud = db.buses[0].baudrate
    assert baud == 1_000_000
    rows = []
    total = 0.0
    for m in db.messages:
        assert m.cycle_time, f"{m.name} has no GenMsgCycleTime"
        bits = worst_case_bits(m.length)
        bps = bits * 1000.0 / m.cycle_time
        rows.append((m.name, m.length, bits, bps))
        total += bps
    return total / baud, rows


def test_worst_case_load_within_budget() -> None:
    load, rows = bus_load()
    print()
    for name, dlc, bits, bps in rows:
        print(f"  {name:15s} DLC {dlc}  {bits:3d} bits  {bps / 1000:7.3f} kbit/s")
    print(f"worst-case bus load: {100 * load:.2f} % of 1 Mbit/s (goal <= {100 * GOAL:.0f} %)")
    assert load <= GOAL
    # The spec's hand calculation: 491.0 kbit/s at the DBC's rates.
    assert abs(load - 0.491) < 1e-9
    assert worst_case_bits(3) == 85 and worst_case_bits(6) == 115 and worst_case_bits(8) == 135


# ---- cross-check of the stuffing term ------------------------------------------------------


def stuff_bits(bits: list[int]) -> int:
    """Stuff bits a CAN transmitter inserts into ``bits`` (a stuff bit after 5 equal bits; the
    stuff bit is the complement and counts towards the next run)."""
    count, run, last = 0, 0, -1
    for b in bits:
        if b == last:
            run += 1
        else:
            last, run = b, 1
        if run == 5:
            count += 1
            last, run = 1 - b, 1
    return count


def max_stuff_bits(length: int) -> int:
    """Brute force over all bit strings of ``length`` (dynamic programming over the run state)."""
    best: dict[tuple[int, int], int] = {(-1, 0): 0}
    for _ in range(length):
        nxt: dict[tuple[int, int], int] = {}
        for (last, run), c in best.items():
            for b in (0, 1):
                r = run + 1 if b == last else 1
                lb, cc = b, c
                if r == 5:
                    lb, r, cc = 1 - b, 1, c + 1
                key = (lb, r)
                if nxt.get(key, -1) < cc:
                    nxt[key] = cc
        best = nxt
    return max(best.values())


def test_stuffing_term_is_the_true_worst_case() -> None:
    for n in range(9):
        length = 34 + 8 * n
        assert max_stuff_bits(length) == (length - 1) // 4, n
    # Exhaustive for small lengths, by enumeration (checks the DP itself).
    for length in range(1, 15):
        worst = max(stuff_bits([(v >> i) & 1 for i in range(length)]) for v in range(1 << length))
        assert worst == max_stuff_bits(length) == max(0, (length - 1) // 4)


def _crc15(bits: list[int]) -> int:
    crc = 0
    for b in bits:
        nxt = b ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if nxt:
            crc ^= 0x4599
    return crc


def _bits_of(value: int, width: int) -> list[int]:
    return [(value >> (width - 1 - i)) & 1 for i in range(width)]


def test_real_frames_never_exceed_the_bound() -> None:
    """Every real DLC-0 frame (all 2048 ids, true CRC-15) and random DLC-8 frames stay within."""
    import random

    def stuffed_region(frame_id: int, data: bytes) -> list[int]:
        bits = [0] + _bits_of(frame_id, 11) + [0, 0, 0] + _bits_of(len(data), 4)
        for byte in data:
            bits += _bits_of(byte, 8)
        return bits + _bits_of(_crc15(bits), 15)

    worst0 = max(stuff_bits(stuffed_region(i, b"")) for i in range(0x800))
    assert worst0 <= (34 - 1) // 4
    rng = random.Random(1)
    worst8 = max(stuff_bits(stuffed_region(0x100, rng.randbytes(8))) for _ in range(5000))
    worst8 = max(worst8, stuff_bits(stuffed_region(0x0, bytes(8))))
    assert worst8 <= (34 + 64 - 1) // 4
    print(f"\nmax stuff bits seen: DLC 0 {worst0} (bound 8), DLC 8 {worst8} (bound 24)")


# ---- docs/protocol.md is generated from the DBC ---------------------------------------------


def _generator() -> ModuleType:
    path = REPO / "tools" / "gen_protocol_doc.py"
    spec = importlib.util.spec_from_file_location("gen_protocol_doc", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_protocol_doc_is_up_to_date() -> None:
    gen = _generator()
    expected = gen.render(gen.DEFAULT_DBC)
    doc = REPO / "docs" / "protocol.md"
    current = doc.read_text() if doc.is_file() else ""
    assert current == expected, (
        "docs/protocol.md is stale (it is generated from protocol/hexa.dbc); regenerate with: "
        "make protocol-doc  (or: python tools/gen_protocol_doc.py)"
    )
    load, _ = bus_load()
    assert f"{100 * load:.2f} % of 1000 kbit/s" in current
