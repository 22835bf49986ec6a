#!/usr/bin/env python3
"""Generate docs/protocol.md from the DBC (src/hexa_hil_bridge/protocol/hexa.dbc).

    python tools/gen_protocol_doc.py            # (re)write docs/protocol.md
    python tools/gen_protocol_doc.py --check    # exit 1 if docs/protocol.md is stale
    make protocol-doc                           # the same as the first line

Tables (messages, signals, value tables, bus load) come from the DBC; the prose sections are
text in this file. The output is deterministic, and a test fails when docs/protocol.md differs
from what this script writes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_DBC = ROOT / "src" / "hexa_hil_bridge" / "protocol" / "hexa.dbc"
DEFAULT_OUT = ROOT / "docs" / "protocol.md"
REGENERATE = "make protocol-doc  (or: python tools/gen_protocol_doc.py)"

try:
    from hexa_hil_bridge import protocol as P
except ImportError:  # not sourced: use the source tree
    sys.path.insert(0, str(ROOT / "src" / "hexa_hil_bridge"))
    from hexa_hil_bridge import protocol as P

# CAN 2.0A data frame, worst-case bit stuffing (the spec's formula)
STUFFED_OVERHEAD = 34  # SOF 1 + id 11 + RTR 1 + IDE 1 + r0 1 + DLC 4 + CRC 15: stuffed bits
FIXED_OVERHEAD = 47  # the 34 above + CRC delim 1 + ACK 2 + EOF 7 + interframe space 3


def frame_bits(dlc: int) -> int:
    """Worst-case bits on the bus of one 11-bit-id data frame with ``dlc`` bytes (incl. IFS)."""
    return 8 * dlc + FIXED_OVERHEAD + (STUFFED_OVERHEAD + 8 * dlc - 1) // 4


def _num(x: float | int | None) -> str:
    if x is None:
        return "–"
    if isinstance(x, float) and x.is_integer():
        x = int(x)
    return f"{x:g}" if isinstance(x, float) else str(x)


def _md(text: str | None) -> str:
    return (text or "").replace("|", "\\|").replace("\n", " ")


def _comment(obj: Any) -> str:
    c = obj.comment
    if isinstance(c, dict):
        c = c.get(None) or next(iter(c.values()), "")
    return _md(c)


def _bits(signal: Any) -> str:
    first, last = signal.start, signal.start + signal.length - 1
    where = f"byte {first // 8}" if first // 8 == last // 8 else f"bytes {first // 8}–{last // 8}"
    return f"{first}–{last} ({where})" if signal.length > 1 else f"{first} (byte {first // 8})"


def _raw_range(signal: Any) -> tuple[int, int]:
    if signal.is_signed:
        return -(1 << (signal.length - 1)), (1 << (signal.length - 1)) - 1
    return 0, (1 << signal.length) - 1


def _load_rows(db: Any) -> tuple[list[list[str]], float, int]:
    baud = db.buses[0].baudrate
    assert baud, "the DBC has no Baudrate attribute"
    rows, total = [], 0.0
    for m in sorted(db.messages, key=lambda m: m.frame_id):
        assert m.cycle_time, f"{m.name} has no GenMsgCycleTime"
        bits = frame_bits(m.length)
        rate = 1000.0 / m.cycle_time
        load = bits * rate
        total += load
        rows.append(
            [
                f"0x{m.frame_id:03X} {m.name}",
                str(m.length),
                f"{8 * m.length} + 47 + ⌊({STUFFED_OVERHEAD} + {8 * m.length} − 1)/4⌋ = {bits}",
                f"{m.cycle_time} ms",
                _num(rate),
                f"{load / 1000:.3f}",
            ]
        )
    return rows, total, baud


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def render(dbc: Path = DEFAULT_DBC) -> str:
    """The text of docs/protocol.md for the DBC at ``dbc``."""
    import cantools

    db = cantools.database.load_file(str(dbc), database_format="dbc")
    assert isinstance(db, cantools.database.can.Database)
    assert db.dbc is not None
    attrs = db.dbc.attributes
    baud = db.buses[0].baudrate
    assert baud, "the DBC has no Baudrate attribute"
    messages = sorted(db.messages, key=lambda m: m.frame_id)
    rel = dbc.resolve().relative_to(ROOT) if dbc.resolve().is_relative_to(ROOT) else dbc
    L: list[str] = []
    w = L.append

    w("# hexa CAN protocol v" + str(db.version))
    w("")
    w(f"<!-- GENERATED from {rel} by tools/gen_protocol_doc.py. Do not edit by hand: change")
    w(f"     the DBC (or the prose in the generator), then run: {REGENERATE} -->")
    w("")
    w(_comment(db.buses[0]))
    w("")
    w(f'- DBC: `{rel}` (VERSION "{db.version}"), installed to')
    w("  `share/hexa_hil_bridge/protocol/hexa.dbc`; Python: `hexa_hil_bridge.protocol`.")
    w(f"- Bus: {attrs['BusType'].value}, bitrate {baud // 1000} kbit/s (DBC attribute `Baudrate`),")
    w("  11-bit identifiers, Intel (little-endian) byte order for every signal.")
    w(f"- Protocol version: {attrs['ProtocolVersion'].value} (heartbeat `hb_protocol_version`).")
    w("- Nodes:")
    for n in db.nodes:
        w(f"  - **{n.name}**: {_comment(n)}")
    w("")

    w("## Messages")
    w("")
    rows = []
    for m in messages:
        receivers = sorted({r for s in m.signals for r in s.receivers})
        assert m.cycle_time, f"{m.name} has no GenMsgCycleTime"
        period = f"{m.cycle_time} ms ({_num(1000 / m.cycle_time)} Hz)"
        rows.append(
            [
                f"0x{m.frame_id:03X}",
                f"[{m.name}](#{m.name.lower()})",
                f"{', '.join(m.senders)} → {', '.join(receivers)}",
                str(m.length),
                period,
                "yes",
                _comment(m),
            ]
        )
    L += _table(["id", "name", "sender → receiver", "DLC", "period", "CRC", "comment"], rows)
    w("")
    w("The periods are the DBC's `GenMsgCycleTime` attributes (the only place to change them).")
    w("")

    for m in messages:
        w(f"### {m.name}")
        w("")
        w(f"id 0x{m.frame_id:03X} ({m.frame_id}), DLC {m.length}, every {m.cycle_time} ms, sent by")
        w(f"{', '.join(m.senders)}. {_comment(m)}")
        w("")
        rows = []
        for s in m.signals:
            lo, hi = _raw_range(s)
            phys = f"{_num(s.minimum)} … {_num(s.maximum)}" if s.minimum is not None else "0"
            rows.append(
                [
                    f"`{s.name}`",
                    _bits(s),
                    f"{'int' if s.is_signed else 'uint'}{s.length}",
                    _num(s.scale),
                    _num(s.offset),
                    s.unit or "",
                    phys,
                    f"{lo} … {hi}",
                    _md(s.comment),
                ]
            )
        L += _table(
            [
                "signal",
                "bits",
                "raw type",
                "scale",
                "offset",
                "unit",
                "range",
                "raw range",
                "comment",
            ],
            rows,
        )
        w("")

    w("## Value tables")
    w("")
    for m in messages:
        for s in m.signals:
            if s.choices:
                w(f"`{m.name}.{s.name}`:")
                w("")
                choices = sorted(s.choices.items())
                L += _table(["value", "name"], [[str(k), str(v)] for k, v in choices])
                w("")
                w(f"Values {max(s.choices) + 1}…{(1 << s.length) - 1} are invalid: the frame is")
                w("rejected (`RangeError` in the Python codec; counted in `st_rejected_frames`).")
                w("")
    w("Fault bits of `TARGET_STATUS.st_faults` (`hexa_hil_bridge.protocol.Fault`):")
    w("")
    L += _table(["bit", "name"], [[str(f.value.bit_length() - 1), str(f.name)] for f in P.Fault])
    w("")
    w("Axis flags in byte 0 of `TARGET_FB_k` (`AxisFlag`, bit 4 + n of the byte):")
    w("")
    L += _table(
        ["bit", "signal", "meaning"],
        [
            ["4", "`fbk_enabled`", "ENABLED: power stage on"],
            ["5", "`fbk_fault`", "FAULT: the axis is in fault"],
            ["6", "`fbk_brake`", "BRAKE: holding brake engaged"],
            ["7", "`fbk_saturated`", "SATURATED: the applied torque is limited"],
        ],
    )
    w("")

    hb_id, hb = P.encode(P.Heartbeat(3, P.Mode.ENABLE))
    w("## CRC")
    w("")
    w("Every frame, the host's and the target's, carries a CRC-8/AUTOSAR in byte 0 (protocol")
    w("v1 had it on the host's frames only):")
    w("polynomial 0x2F, init 0xFF, no input/output reflection, final xor 0xFF; check value")
    w(f'`crc8(b"123456789") = 0x{P.crc8(b"123456789"):02X}`. It is computed over the two bytes')
    w("of the 11-bit id, little-endian (`id & 0xFF`, `id >> 8`), followed by the frame's bytes")
    w("1 … DLC−1 (everything but the CRC byte). Including the id means a valid payload on the")
    w("wrong id fails the check. A receiver rejects (and counts) a frame whose CRC differs.")
    w("")
    version = P.PROTOCOL_VERSION
    w(f"Example: heartbeat, counter 3, ENABLE, version {version} → id 0x{hb_id:03X}, bytes")
    w(f"`{hb.hex(' ')}`: crc8(`80 00 {hb[1:].hex(' ')}`) = 0x{hb[0]:02X}.")
    w("")
    w("Every single-bit error in a frame is detected (the tests flip each bit), and random")
    w("payloads pass with probability 1/256 (the fuzz test measures it). The host drops and")
    w("counts a target frame whose CRC differs (`rx_malformed`); it never reaches the")
    w("multi-turn count, a drive state or the controller.")
    w("")

    w("## Counters")
    w("")
    w("Every message carries a 4-bit rolling counter (0 … 15), +1 per frame sent on that id.")
    w("A receiver accepts a frame whose counter is 1 … 3 ahead (mod 16) of the last accepted one")
    w("on that id; equal means repeated, anything else stale or a jump: the frame is rejected and")
    w("counted (`st_rejected_frames`, fault COUNTER_ERRORS when too many). The first frame after")
    w("boot or reset is accepted whatever its counter (`counter_ok(None, c)` is true).")
    w("")
    w("That is the target's rule for the host's frames. The host is stricter with the target's,")
    w("because a random frame passes a CRC-8 once in 256 (a CRC is no authentication):")
    w("")
    w("- A feedback frame is taken only if its counter is exactly 1 ahead of the last one taken")
    w("  on its axis. Any other counter (frames lost, a reboot, a forged frame) makes it wait:")
    w("  the next frame on the axis is taken if it is 1 ahead of the waiting one and consistent")
    w("  with it (see Plausibility). A forged frame never gets through that way, because the")
    w("  genuine frame after it could be 1 ahead of it only by repeating the last one taken. An")
    w("  axis also starts that way: at start-up, more than 8 cycles after its last frame (the")
    w("  counter may have wrapped) and after the bridge dropped a backlog of received frames.")
    w("  Each frame lost costs one more frame.")
    w("- A status or effort frame is taken one frame late: once the next frame on its id is")
    w("  1 … 3 ahead of it. A forged frame that passed the CRC clashes with the genuine frame")
    w("  after it; both are dropped (the next genuine one comes 40 ms later). After 3 misses in")
    w("  a row (the target rebooted: its counters start at 0) the stream starts again.")
    w("")

    w("## Positions")
    w("")
    w("`fbk_position` is the low 20 bits (unsigned) of the target's multi-turn count, with")
    w(f"{P.COUNTS_PER_REV} (2^20) counts per revolution of the drive angle q: the angle within")
    w("the turn, 0 … 2π. The host rebuilds the continuous count (`PositionUnwrapper`) by adding")
    w("the shortest signed step (modulo one turn) between two frames, which is unambiguous while")
    w("a drive moves less than half a turn between two frames (at 20 rad/s, the fastest a drive")
    w("goes, 157 ms without a frame). At start-up (and after `resync_positions`) the host takes")
    w("the angle within the turn: on the ring every turn of a carriage is the same place.")
    w("(Protocol v1 sent 24 signed bits, ±8 turns; v2 gave 4 of them to the CRC byte.)")
    w("")
    w("## Plausibility")
    w("")
    w("The host drops and counts (`rx_implausible`) a feedback frame the motion cannot explain.")
    w("With dt the time between it and the last frame taken on its axis (one cycle, 2 ms),")
    w("v₀, v its velocity and that frame's, Δq the position step, `max_drive_speed` 50 rad/s")
    w("and A = `max_drive_acceleration` 1000 rad/s² (BridgeConfig):")
    w("")
    w("    |Δq| ≤ 50 rad/s · max(receive time since the last frame, 2 cycles)")
    w("    |v − v₀| ≤ A·dt + 2·(1/128 rad/s)")
    w("    |Δq − dt·(v₀ + v)/2| ≤ dt·(|v − v₀| + A·dt/4 + 1/128 rad/s) + 2·(2π/2^20 rad)")
    w("")
    w("These rules and the counter rules above are `FeedbackAxes` in")
    w("`hexa_hil_bridge/feedback.py` (the reference, in Python) and `_fastbridge.c` (the same")
    w("class in C, which the bridge uses when it is built; a test holds the two to the same")
    w("results bit for bit).")
    w("")
    w("The second line is what the drive can do (the default plant reaches 450 rad/s² at most:")
    w("10 N·m of motor and 20 N·m of brake on 0.0448 kg·m²). The third allows the mean velocity")
    w("over the step to differ from the mean of the two reported ones by the acceleration's")
    w("share and by the velocity filter's lag (the simulated target's encoder velocity, a")
    w("1 ms first-order filter, gives Δq/dt − (v₀ + v)/2 = 0.66·(v − v₀)); a board whose")
    w("velocity lags its position by more than 1.5 cycles needs a larger A, and A = 0 turns")
    w("both lines off. A velocity at the wire's limit (±16 rad/s) skips the third line. On the")
    w("simulated target under bang-bang torques of ±12 N·m with braking stops and 0 / 5 / 30 %")
    w("of the frames lost, genuine frames used at most 45 % of either allowance.")
    w("")
    w("What gets through: a random frame on a feedback id with the right length passes the CRC")
    w("(1/256), the counter (1/16), the velocity line (≈ 4/32 near standstill) and the position")
    w("line (≈ 0.006 rad of 2π): about 3·10⁻⁸ per frame, one per ~4,500 floods of the fuzz")
    w("test (100,000 frames, ~7,500 of them feedback-shaped). Measured with the fuzz test's")
    w("frame mix against `BridgeCore` and the C target standing (`tools/forged_floods.py`):")
    w("with the rules above no forged position, velocity, effort or status in 600 floods;")
    w("with the rules before them (counter 1 … 3 ahead, speed bound only, status and effort")
    w("taken at once) a forged position or velocity in 168 of 600 floods, a forged effort in")
    w("10 and a forged boot count in 54.")
    w("")

    rows, total, baud = _load_rows(db)
    w("## Bus load (worst-case bit stuffing)")
    w("")
    w("For an 11-bit-id data frame with n data bytes, the bits on the bus are at most")
    w("")
    w("    bits(n) = 8·n + 47 + ⌊(34 + 8·n − 1) / 4⌋")
    w("")
    w("47 = SOF 1 + identifier 11 + RTR 1 + IDE 1 + r0 1 + DLC 4 + CRC 15 (these 34 bits and")
    w("the 8·n data bits are subject to stuffing) + CRC delimiter 1 + ACK 2 + EOF 7 +")
    w("interframe space 3. After five equal bits the transmitter inserts a complementary stuff")
    w("bit, which itself starts the next run, so the worst case over L = 34 + 8·n stuffed bits")
    w("is one stuff bit for the first 5 bits and then one per further 4 bits: ⌊(L − 1)/4⌋.")
    w("")
    L += _table(["message", "DLC", "bits (worst case)", "period", "frames/s", "kbit/s"], rows)
    w("")
    w(f"Total: **{total / 1000:.3f} kbit/s = {100 * total / baud:.2f} % of {baud // 1000} kbit/s**")
    w("(goal ≤ 50 %). Computed from the DBC's `GenMsgCycleTime` and `Baudrate`;")
    w("`test_bus_budget.py` recomputes it and checks the goal. At a reduced cycle (e.g. 50 Hz")
    w("inside User-Mode Linux) the load scales down accordingly.")
    w("")

    w("## C code and the C2000 (C28x) target")
    w("")
    w("`cantools generate_c_source --database-name hexa hexa.dbc` writes `hexa.h`/`hexa.c`: one")
    w("struct per message holding the raw signal values, `hexa_<message>_pack()`/`_unpack()`")
    w("over a `uint8_t` array, and scaling helpers. `test_c_codegen.py` compiles it with")
    w("`gcc -Wall -Wextra -Wpedantic -Werror -std=c99` together with `test/c/vectors_main.c`")
    w("and the firmware's `firmware_c/hexa_bytes.c`, checks pack/unpack byte for byte against")
    w("the Python codec, and checks the firmware's CRC-8 (`hexa_crc8()`/`hexa_frame_crc()`)")
    w("against the Python CRC. The CRC signal is packed like any other: compute")
    w("`hexa_frame_crc()` over the packed frame, then store it in byte 0.")
    w("")
    w("On the C28x `char` is 16 bits (`CHAR_BIT == 16`, `sizeof(int) == 1`) and the compiler")
    w("defines no `uint8_t`/`int8_t`. Concretely, for the firmware:")
    w("")
    w("1. Map `uint8_t` to `uint16_t` (as C2000Ware does) before including `hexa.h`. Every")
    w("   `uint8_t` array element then holds **one octet in its low 8 bits**: the generated")
    w("   pack functions mask each element with an 8-bit mask (`& 0xffu`), so they write clean")
    w("   octets, and the unpack functions mask every element they read, so garbage in the upper")
    w("   8 bits of a word is ignored. `memset(dst, 0, n)` and the `size` arguments count")
    w("   elements (= octets) there, so the DLC values stay right. This one-octet-per-word layout")
    w("   is what a CAN driver that takes `uint16_t data[]` with one byte per element expects;")
    w("   if the driver (or a message RAM) holds two octets per 16-bit word, convert with the")
    w("   `__byte(buf, i)` intrinsic (octet i of a packed buffer) before `_unpack()` and after")
    w("   `_pack()`; do not cast such a buffer to the generated functions' pointer type.")
    w("2. `int` is 16 bits: a generated sign extension `1u << n` with n ≥ 16 (a signed signal")
    w("   wider than 16 bits) is undefined with a 16-bit `unsigned int` and must be widened to")
    w("   `1ul << n`. Protocol v2 has none (v1's signed 24-bit positions had six);")
    w("   `test_c28x_shift_patch` checks that and re-runs the vectors with the patch applied.")
    w("   The other constants (`0xff000000u`) already become `unsigned long` by their size.")
    w("3. Structs of `uint8_t` fields take 16 bits per field (`sizeof` counts 16-bit words);")
    w("   never `memcpy` a struct onto a frame, always go through `_pack()`/`_unpack()`.")
    w("4. The CRC code must not rely on 8-bit wrap-around: `hexa_crc8_update()` masks with")
    w("   `& 0xFFu` after every shift, which is what makes it correct with 16-bit chars.")
    w("5. `double` is 32 bits under COFF (64 bits under EABI); the firmware does not need the")
    w("   floating-point helpers: generate with `--no-floating-point-numbers` and scale in")
    w("   fixed point (0.001 N·m, 0.1 N·m, 1/128 rad/s per LSB).")
    w("")
    w("## Regenerating this file")
    w("")
    w("    " + REGENERATE)
    w("")
    return "\n".join(L)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dbc", type=Path, default=DEFAULT_DBC)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--check", action="store_true", help="exit 1 if --out is stale")
    args = parser.parse_args(argv)
    text = render(args.dbc)
    if args.check:
        current = args.out.read_text() if args.out.is_file() else ""
        if current != text:
            print(f"{args.out} is stale; regenerate with: {REGENERATE}", file=sys.stderr)
            return 1
        return 0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
