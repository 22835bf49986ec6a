"""The C side of the protocol: cantools-generated C from the DBC, checked against Python.

``cantools generate_c_source`` turns hexa.dbc into hexa.h/hexa.c; they are compiled with
``gcc -Wall -Wextra -Wpedantic -Werror -std=c99`` together with test/c/vectors_main.c, which
packs/unpacks test vectors written here by the Python fast-path codec and checks its own
CRC-8/AUTOSAR (the starting point for the firmware) against the Python CRC bytes.
"""

from __future__ import annotations

import random
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from hexa_hil_bridge import protocol as P

C_DIR = Path(__file__).resolve().parent / "c"
#: the firmware's byte layer and CRC (hexa_bytes.c), which the vectors check against Python
FIRMWARE_DIR = Path(__file__).resolve().parents[1] / "firmware_c"
GCC = shutil.which("gcc")
CFLAGS = ["-Wall", "-Wextra", "-Wpedantic", "-Werror", "-std=c99", "-O2"]

pytestmark = pytest.mark.skipif(GCC is None, reason="gcc is not installed: C codegen not checked")


def _random_raw(signal: Any, rng: random.Random) -> int:
    """A random raw value of a DBC signal, biased to its edges."""
    if signal.name.endswith("_reserved"):
        return 0
    if signal.is_signed:
        lo, hi = -(1 << (signal.length - 1)), (1 << (signal.length - 1)) - 1
    else:
        lo, hi = 0, (1 << signal.length) - 1
    if signal.choices:
        lo, hi = min(signal.choices), max(signal.choices)
    return rng.choice(
        [lo, hi, 0 if lo <= 0 <= hi else lo, rng.randint(lo, hi), rng.randint(lo, hi)]
    )


def _message_from_raw(frame_id: int, raw: dict[str, int]) -> P.Message:
    """Build the Python message whose fields are the given raw signal values."""
    r = list(raw.values())  # DBC order (sorted by start bit)
    if frame_id == P.ID_HEARTBEAT:
        return P.Heartbeat(r[1], P.Mode(r[2]), r[3])
    if frame_id in P.ID_COMMAND:
        return P.Command(frame_id - 0x100, r[1], (r[3] * 0.001, r[4] * 0.001, r[5] * 0.001))
    if frame_id in P.ID_FEEDBACK:
        flags = P.AxisFlag(r[2] | r[3] << 1 | r[4] << 2 | r[5] << 3)
        return P.Feedback(frame_id - 0x200, r[1], flags, r[6], r[7] / 128.0)
    if frame_id == P.ID_STATUS:
        return P.Status(r[1], P.State(r[2]), P.Fault(r[3]), r[4], r[5], r[6], r[7])
    assert frame_id == P.ID_EFFORT
    return P.Effort(r[1], tuple(v * 0.1 for v in r[2:8]))


def write_vectors(path: Path, per_message: int = 200, seed: int = 20240611) -> int:
    """Write test vectors (fast-path codec) for every DBC message; returns their number."""
    rng = random.Random(seed)
    db = P.load_database()
    lines = ["# id dlc bytes n signal=raw ... (written by test_c_codegen.py, Python fast path)"]
    for message in db.messages:
        for _ in range(per_message):
            raw = {s.name: _random_raw(s, rng) for s in message.signals}
            frame_id, data = P.encode(_message_from_raw(message.frame_id, raw))
            assert frame_id == message.frame_id
            raw[message.signals[0].name] = data[0]  # the CRC signal carries Python's CRC
            # The raw values must be what the bytes carry (cantools as the referee).
            assert message.decode(data, decode_choices=False, scaling=False) == raw
            pairs = " ".join(f"{k}={v}" for k, v in raw.items())
            lines.append(f"{frame_id:03X} {len(data)} {data.hex()} {len(raw)} {pairs}")
    path.write_text("\n".join(lines) + "\n")
    return len(lines) - 1


def _generate(out: Path) -> None:
    subprocess.run(
        [sys.executable, "-m", "cantools", "generate_c_source", "--database-name", "hexa"]
        + ["-o", str(out), str(P.dbc_path())],
        check=True,
        capture_output=True,
        text=True,
    )
    assert (out / "hexa.h").is_file() and (out / "hexa.c").is_file()


def _build_and_run(src_dir: Path, vectors: Path, extra: list[str] | None = None) -> str:
    exe = src_dir / "vectors_main"
    assert GCC is not None
    cmd = [GCC, *CFLAGS, *(extra or []), "-I", str(src_dir), "-I", str(FIRMWARE_DIR)]
    cmd += ["-o", str(exe), str(src_dir / "hexa.c"), str(FIRMWARE_DIR / "hexa_bytes.c")]
    cmd += [str(C_DIR / "vectors_main.c")]
    build = subprocess.run(cmd, capture_output=True, text=True)
    assert build.returncode == 0, f"gcc failed:\n{' '.join(cmd)}\n{build.stderr}"
    run = subprocess.run([str(exe), str(vectors)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, f"C vector check failed:\n{run.stdout}\n{run.stderr}"
    return run.stdout


def test_generated_c_matches_python_fast_path(tmp_path: Path) -> None:
    _generate(tmp_path)
    vectors = tmp_path / "vectors.txt"
    n = write_vectors(vectors)
    out = _build_and_run(tmp_path, vectors)
    print(out)
    assert f"vectors: {n}, failed: 0" in out
    assert f"frame CRCs checked: {n}, failed: 0" in out


# On C28x `unsigned int` is 16 bits, so a generated `1u << 16..31` (the sign extension of a
# signed signal wider than 16 bits) would be undefined there; the C28x port widens such shifts to
# `1ul`. Protocol v2 has none (the 20-bit positions are unsigned; v1's signed 24-bit ones had
# six); the check stays for the next DBC change, and the patched source must still pass.
_WIDE_SHIFT = re.compile(r"\b1u << (1[6-9]|2[0-9]|3[01])\b")


def test_c28x_shift_patch(tmp_path: Path) -> None:
    _generate(tmp_path)
    source = (tmp_path / "hexa.c").read_text()
    hits = _WIDE_SHIFT.findall(source)
    assert hits == [], f"unexpected wide shifts in generated C: {hits}"
    (tmp_path / "hexa.c").write_text(_WIDE_SHIFT.sub(r"1ul << \1", source))
    vectors = tmp_path / "vectors.txt"
    n = write_vectors(vectors, per_message=50, seed=7)
    out = _build_and_run(tmp_path, vectors)
    assert f"vectors: {n}, failed: 0" in out


def test_generated_c_without_floating_point(tmp_path: Path) -> None:
    """The firmware build may drop the float helpers; that variant must compile too."""
    subprocess.run(
        [sys.executable, "-m", "cantools", "generate_c_source", "--database-name", "hexa"]
        + ["--no-floating-point-numbers", "-o", str(tmp_path), str(P.dbc_path())],
        check=True,
        capture_output=True,
    )
    # Only the *_encode(double)/*_decode() helpers go (cantools 45 keeps *_is_in_phys_range).
    assert "_encode(double" not in (tmp_path / "hexa.h").read_text()
    vectors = tmp_path / "vectors.txt"
    write_vectors(vectors, per_message=20, seed=3)
    _build_and_run(tmp_path, vectors)
