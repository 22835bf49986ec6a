"""The CAN codec: fast path == cantools path, CRC, lengths, ids, ranges, counters, positions."""

from __future__ import annotations

import math
import random
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexa_hil_bridge import protocol as P
from hexa_hil_bridge.protocol import cantools_ref as PC

COMMAND_IDS = frozenset(P.ID_COMMAND)
ALL_IDS = P.HOST_IDS | P.TARGET_IDS
MESSAGE_TYPES = (P.Heartbeat, P.Command, P.Feedback, P.Status, P.Effort)
DLC = {P.ID_HEARTBEAT: 3, **dict.fromkeys(P.ID_COMMAND, 8), **dict.fromkeys(P.ID_FEEDBACK, 6)}
DLC.update({P.ID_STATUS: 8, P.ID_EFFORT: 8})

# ---- strategies: values on the signal grids (exact round trips) -----------------------------

counters = st.integers(0, 15)
u8 = st.integers(0, 255)
cmd_efforts = st.integers(-32768, 32767).map(lambda r: r * 0.001)
velocities = st.integers(-2048, 2047).map(lambda r: r / 128.0)
fb_efforts = st.integers(-128, 127).map(lambda r: r * 0.1)

heartbeats = st.builds(P.Heartbeat, counters, st.sampled_from(P.Mode), u8)
commands = st.builds(
    P.Command, st.integers(0, 1), counters, st.tuples(cmd_efforts, cmd_efforts, cmd_efforts)
)
feedbacks = st.builds(
    P.Feedback,
    st.integers(0, 5),
    counters,
    st.integers(0, 15).map(P.AxisFlag),
    st.integers(0, (1 << 20) - 1),
    velocities,
)
statuses = st.builds(
    P.Status,
    counters,
    st.sampled_from(P.State),
    st.integers(0, 0xFFFF).map(P.Fault),
    u8,
    u8,
    u8,
    u8,
)
efforts = st.builds(P.Effort, counters, st.lists(fb_efforts, min_size=6, max_size=6).map(tuple))
messages = st.one_of(heartbeats, commands, feedbacks, statuses, efforts)


@settings(max_examples=3000, deadline=None)
@given(messages)
def test_round_trip_fast_and_cantools_agree(msg: P.Message) -> None:
    fast = P.encode(msg)
    assert fast == PC.encode_cantools(msg)
    frame_id, data = fast
    assert len(data) == DLC[frame_id]
    assert P.decode(frame_id, data) == msg
    assert PC.decode_cantools(frame_id, data) == msg
    assert P.decode(frame_id, bytearray(data)) == msg


@settings(max_examples=2000, deadline=None)
@given(
    st.integers(0, 1),
    counters,
    st.tuples(*[st.floats(-33.0, 33.0, allow_nan=False)] * 3),
)
def test_off_grid_values_round_like_cantools(group: int, counter: int, e: tuple) -> None:
    """Off-grid and out-of-range floats: both paths agree on bytes or both raise RangeError."""
    msg = P.Command(group, counter, e)
    try:
        fast = P.encode(msg)
    except P.RangeError:
        with pytest.raises(P.RangeError):
            PC.encode_cantools(msg)
        assert any(round(x / 0.001) not in range(-32768, 32768) for x in e)
        return
    assert fast == PC.encode_cantools(msg)
    decoded = P.decode(*fast)
    assert isinstance(decoded, P.Command)
    assert all(abs(a - b) <= 0.0005 + 1e-12 for a, b in zip(decoded.efforts, e, strict=True))


@settings(max_examples=3000, deadline=None)
@given(st.sampled_from(sorted(ALL_IDS)), st.data())
def test_any_frame_decodes_identically_on_both_paths(frame_id: int, data: st.DataObject) -> None:
    """Random bytes on a protocol id (right length, host CRC made valid half of the time)."""
    payload = bytearray(data.draw(st.binary(min_size=DLC[frame_id], max_size=DLC[frame_id])))
    if frame_id in P.HOST_IDS and data.draw(st.booleans()):
        payload[0] = P.frame_crc(frame_id, payload[1:])
    outcomes: list[object] = []
    for decode in (P.decode, PC.decode_cantools):
        try:
            outcomes.append(decode(frame_id, bytes(payload)))
        except P.ProtocolError as e:
            outcomes.append(type(e))
    assert outcomes[0] == outcomes[1]
    if isinstance(outcomes[0], MESSAGE_TYPES):  # decoded: re-encodes to the same bytes
        assert P.encode(outcomes[0]) == (frame_id, bytes(payload))


def test_crc8_check_value_and_frame_crc() -> None:
    assert P.crc8(b"123456789") == 0xDF
    assert P.crc8(b"") == 0x00  # init 0xFF xor out 0xFF
    assert P.frame_crc(0x100, b"\x01") == P.crc8(b"\x00\x01\x01")
    # The id is part of the CRC: the same payload on the other command id fails.
    _, data = P.encode(P.Command(0, 1, (1.0, 2.0, 3.0)))
    with pytest.raises(P.CrcError):
        P.decode(0x101, data)


@pytest.mark.parametrize(
    "msg",
    [
        P.Heartbeat(5, P.Mode.ENABLE),
        P.Heartbeat(0, P.Mode.FAULT_RESET, 0),
        P.Command(0, 9, (1.234, -0.001, 32.767)),
        P.Command(1, 15, (-32.768, 0.0, 5.5)),
    ],
)
def test_any_flipped_bit_in_a_host_frame_is_a_crc_error(msg: P.Message) -> None:
    frame_id, data = P.encode(msg)
    for bit in range(8 * len(data)):
        bad = bytearray(data)
        bad[bit // 8] ^= 1 << (bit % 8)
        with pytest.raises(P.CrcError):
            P.decode(frame_id, bytes(bad))
        with pytest.raises(P.CrcError):
            PC.decode_cantools(frame_id, bytes(bad))


def test_wrong_length_is_a_length_error() -> None:
    for frame_id in sorted(ALL_IDS):
        for n in range(0, 65):
            if n == DLC[frame_id]:
                continue
            for decode in (P.decode, PC.decode_cantools):
                with pytest.raises(P.LengthError):
                    decode(frame_id, bytes(n))
    with pytest.raises(P.LengthError):
        P.decode(P.ID_STATUS, "12345678")  # type: ignore[arg-type]
    with pytest.raises(P.LengthError):
        P.decode(P.ID_STATUS, None)  # type: ignore[arg-type]


def test_unknown_id_is_an_unknown_id_error() -> None:
    unknown = [i for i in range(0x800) if i not in ALL_IDS] + [-1, 0x800, 0x1FFFFFFF, 1 << 40]
    for frame_id in unknown:
        with pytest.raises(P.UnknownIdError):
            P.decode(frame_id, bytes(8))
    for frame_id in unknown[::37]:
        with pytest.raises(P.UnknownIdError):
            PC.decode_cantools(frame_id, bytes(8))
    with pytest.raises(P.UnknownIdError):
        P.decode([0x80], bytes(3))  # type: ignore[arg-type]


def _with_crc(frame_id: int, body: bytes) -> bytes:
    return bytes((P.frame_crc(frame_id, body),)) + body


def test_enum_and_reserved_out_of_range_are_range_errors() -> None:
    for mode in range(4, 16):
        frame = _with_crc(P.ID_HEARTBEAT, bytes((mode << 4 | 3, 1)))
        for decode in (P.decode, PC.decode_cantools):
            with pytest.raises(P.RangeError):
                decode(P.ID_HEARTBEAT, frame)
    for state in range(5, 16):
        frame = _with_crc(P.ID_STATUS, bytes((state << 4, 0, 0, 0, 0, 0, 0)))
        for decode in (P.decode, PC.decode_cantools):
            with pytest.raises(P.RangeError):
                decode(P.ID_STATUS, frame)
    for reserved in range(1, 16):
        for frame_id in P.ID_COMMAND:
            frame = _with_crc(frame_id, bytes((reserved << 4,)) + bytes(6))
            with pytest.raises(P.RangeError):
                P.decode(frame_id, frame)
        for decode in (P.decode, PC.decode_cantools):
            with pytest.raises(P.RangeError):  # the effort frame's reserved bits
                decode(P.ID_EFFORT, _with_crc(P.ID_EFFORT, bytes(6) + bytes((reserved << 4,))))
    # The version is not checked by the codec: the target flags VERSION_MISMATCH itself.
    hb = P.decode(P.ID_HEARTBEAT, _with_crc(P.ID_HEARTBEAT, bytes((0x11, 2))))
    assert hb == P.Heartbeat(1, P.Mode.ENABLE, 2)


@pytest.mark.parametrize(
    "msg",
    [
        P.Heartbeat(16, P.Mode.ENABLE),
        P.Heartbeat(-1, P.Mode.ENABLE),
        P.Heartbeat(0, 4),  # type: ignore[arg-type]
        P.Heartbeat(0, P.Mode.ENABLE, 256),
        P.Command(2, 0, (0.0, 0.0, 0.0)),
        P.Command(0, 0, (32.768, 0.0, 0.0)),
        P.Command(0, 0, (0.0, -32.769, 0.0)),
        P.Command(0, 0, (0.0, 0.0, math.nan)),
        P.Command(0, 0, (math.inf, 0.0, 0.0)),
        P.Command(0, 0, (0.0, 0.0)),  # type: ignore[arg-type]
        P.Feedback(6, 0, P.AxisFlag(0), 0, 0.0),
        P.Feedback(0, 0, P.AxisFlag(0), 1 << 20, 0.0),
        P.Feedback(0, 0, P.AxisFlag(0), -1, 0.0),
        P.Feedback(0, 0, P.AxisFlag(0), 0, 16.0),
        P.Feedback(0, 0, 16, 0, 0.0),  # type: ignore[arg-type]
        P.Status(0, 5, P.Fault(0), 0, 0, 0, 0),  # type: ignore[arg-type]
        P.Status(0, P.State.IDLE, 1 << 16, 0, 0, 0, 0),  # type: ignore[arg-type]
        P.Status(16, P.State.IDLE, P.Fault(0), 0, 0, 0, 0),
        P.Status(0, P.State.IDLE, P.Fault(0), 256, 0, 0, 0),
        P.Effort(0, (12.8, 0.0, 0.0, 0.0, 0.0, 0.0)),
        P.Effort(0, (0.0,) * 5),
    ],
)
def test_unrepresentable_values_are_range_errors(msg: P.Message) -> None:
    with pytest.raises(P.RangeError):
        P.encode(msg)
    with pytest.raises(P.RangeError):
        PC.encode_cantools(msg)


def test_encode_rejects_non_messages() -> None:
    with pytest.raises(TypeError):
        P.encode("HOST_HEARTBEAT")  # type: ignore[arg-type]


def test_edges_and_rounding() -> None:
    # The int8 efforts: -12.8 and 12.7 are the ends; rounding to 0.1 N·m like cantools.
    e = P.Effort(3, (-12.8, 12.7, 0.04, 0.06, -0.06, 1.0))
    frame = P.encode(e)
    assert frame == PC.encode_cantools(e)
    decoded = P.decode(*frame)
    assert isinstance(decoded, P.Effort)
    assert decoded.efforts == (-128 * 0.1, 127 * 0.1, 0.0, 0.1, -0.1, 10 * 0.1)
    # Command: the int16 ends.
    c = P.decode(*P.encode(P.Command(1, 0, (-32.768, 32.767, -0.0004))))
    assert isinstance(c, P.Command) and c.efforts == (-32.768, 32.767, 0.0)
    # Feedback: the position is the 20-bit wire value, the velocity in 1/128 rad/s.
    f = P.decode(*P.encode(P.Feedback(5, 1, P.AxisFlag.SATURATED, (1 << 20) - 1, -16.0)))
    assert f == P.Feedback(5, 1, P.AxisFlag.SATURATED, (1 << 20) - 1, -16.0)
    data = P.encode(P.Feedback(0, 0, P.AxisFlag(0), P.wrap_position(-1), 0.0))[1]
    assert data[1:] == bytes((0, 255, 255, 15, 0)) and data[0] == P.frame_crc(0x200, data[1:])


def test_counter_ok_cases() -> None:
    assert P.counter_ok(None, 0) and P.counter_ok(None, 15)
    assert not P.counter_ok(5, 5)  # repeated
    assert P.counter_ok(5, 6) and P.counter_ok(5, 7) and P.counter_ok(5, 8)  # 1..3 ahead
    assert not P.counter_ok(5, 9)  # 4 ahead
    assert not P.counter_ok(5, 4)  # behind (stale)
    assert P.counter_ok(15, 0) and P.counter_ok(14, 1) and P.counter_ok(13, 0)  # wraps
    assert not P.counter_ok(15, 4)
    assert P.counter_ok(5, 10, max_gap=5) and not P.counter_ok(5, 11, max_gap=5)
    assert not P.counter_ok(None, 16) and not P.counter_ok(3, -1)
    for last in range(16):
        accepted = [n for n in range(16) if P.counter_ok(last, n)]
        assert accepted == sorted((last + k) & 0xF for k in (1, 2, 3))
    c = 0
    for _ in range(40):
        c2 = P.next_counter(c)
        assert P.counter_ok(c, c2) and 0 <= c2 <= 15
        c = c2
    assert P.next_counter(15) == 0


def test_counts_and_radians() -> None:
    assert P.counts_to_rad(P.COUNTS_PER_REV) == pytest.approx(2 * math.pi)
    assert P.rad_to_counts(math.pi) == P.COUNTS_PER_REV // 2
    assert P.rad_to_counts(-2 * math.pi * 100) == -100 * P.COUNTS_PER_REV
    for c in (0, 1, -1, 123456789, -987654321):
        assert P.rad_to_counts(P.counts_to_rad(c)) == c
    w = P.wrap_position
    assert w(0) == 0 and w((1 << 20) - 1) == (1 << 20) - 1
    assert w(1 << 20) == 0 and w(-1) == (1 << 20) - 1 and w(5 * (1 << 20) + 7) == 7


@pytest.mark.parametrize("direction", [1, -1])
def test_position_unwrapper_many_wraps(direction: int) -> None:
    rng = random.Random(42 + direction)
    true = 12345  # a first wire value is the angle within the turn
    unwrapper = P.PositionUnwrapper()
    assert unwrapper.update(P.wrap_position(true)) == true
    wraps_before = true >> 20
    for _ in range(20000):
        # Mostly forward (or backward) steps up to just under half a turn, some the other way.
        step = rng.randint(-(1 << 17), (1 << 19) - 1) * direction
        true += step
        assert unwrapper.update(P.wrap_position(true)) == true
    assert abs((true >> 20) - wraps_before) > 1000  # many 20-bit wraps
    # Back the other way, at full speed.
    for _ in range(5000):
        true -= ((1 << 19) - 1) * direction
        assert unwrapper.update(P.wrap_position(true)) == true
    unwrapper.reset()
    assert unwrapper.update(5) == 5


def test_position_unwrapper_peek_then_accept_is_update() -> None:
    rng = random.Random(7)
    for initial in (None, 50 * P.COUNTS_PER_REV + 777):
        a, b = P.PositionUnwrapper(initial), P.PositionUnwrapper(initial)
        true = 12345 if initial is None else initial
        for i in range(3000):
            if i:  # (the first frame: the angle within the turn, or near ``initial``)
                true += rng.randint(-(1 << 19) + 1, (1 << 19) - 1)
            wire = P.wrap_position(true) + rng.choice((0, 1 << 20, -(1 << 20)))  # wrapped first
            before = b.peek(wire)
            assert b.peek(wire) == before  # peeking takes nothing
            b.accept(wire, before)
            assert a.update(wire) == before == true


def test_position_unwrapper_initial_counts() -> None:
    start = 50 * P.COUNTS_PER_REV + 777  # beyond the 20-bit range
    unwrapper = P.PositionUnwrapper(initial_counts=start)
    assert unwrapper.update(P.wrap_position(start + 1000)) == start + 1000
    assert unwrapper.update(P.wrap_position(start - 10)) == start - 10
    unwrapper.reset()
    assert unwrapper.update(P.wrap_position(start)) == start
    # An int outside the 20-bit range is wrapped first.
    assert P.PositionUnwrapper().update(1 << 20) == 0


def _fuzz(rng: random.Random, frames: list[tuple[int, bytes]]) -> dict[str, int]:
    stats = {"decoded": 0, "errors": 0, "cmd_frames": 0, "cmd_crc_ok": 0, "cmd_decoded": 0}
    for frame_id, data in frames:
        crc_ok = (
            frame_id in ALL_IDS
            and len(data) == DLC[frame_id]
            and data[0] == P.frame_crc(frame_id, data[1:])
        )
        if frame_id in COMMAND_IDS and len(data) == 8:
            stats["cmd_frames"] += 1
            stats["cmd_crc_ok"] += crc_ok
        try:
            msg = P.decode(frame_id, data)
        except P.ProtocolError:
            stats["errors"] += 1
            continue
        # Anything else propagates and fails the test.
        stats["decoded"] += 1
        assert frame_id in ALL_IDS and len(data) == DLC[frame_id]
        assert crc_ok, f"frame 0x{frame_id:03X} {data.hex()} decoded with a bad CRC"
        if frame_id in COMMAND_IDS:
            stats["cmd_decoded"] += 1
        assert P.encode(msg) == (frame_id, data)
    return stats


def test_fuzz_100k_random_frames() -> None:
    rng = random.Random(0xC0FFEE)
    frames = []
    for _ in range(100_000):
        n = rng.randint(0, 8)
        frames.append((rng.randint(0, 0x7FF), rng.randbytes(n)))
    t0 = time.perf_counter()
    stats = _fuzz(rng, frames)
    dt = time.perf_counter() - t0
    print(f"\nuniform fuzz (ids 0..0x7FF, 0..8 bytes): {stats} in {dt:.2f} s")
    assert stats["decoded"] + stats["errors"] == 100_000


def test_fuzz_100k_frames_on_command_ids() -> None:
    """Random payloads of the right length on the command ids: ~1/256 pass the CRC."""
    rng = random.Random(0xBADC0DE)
    frames = [(rng.choice(P.ID_COMMAND), rng.randbytes(8)) for _ in range(100_000)]
    stats = _fuzz(rng, frames)
    rate = stats["cmd_crc_ok"] / stats["cmd_frames"]
    print(
        f"\ncommand-id fuzz: {stats['cmd_crc_ok']} of {stats['cmd_frames']} random frames "
        f"pass the CRC ({rate * 256:.2f}/256), {stats['cmd_decoded']} decode "
        f"(the rest have reserved bits set)"
    )
    # Binomial(100000, 1/256): mean 390.6, sigma 19.7; 6 sigma bounds.
    assert 270 <= stats["cmd_crc_ok"] <= 510
    # Reserved nibble must also be 0: ~1/16 of the CRC-valid ones decode.
    assert stats["cmd_decoded"] <= stats["cmd_crc_ok"]


def test_fuzz_protocol_ids_any_length_cantools_agrees() -> None:
    """Random frames on protocol ids (any length): both decoders give the same outcome."""
    rng = random.Random(99)
    ids = sorted(ALL_IDS)
    for _ in range(5000):
        frame_id = rng.choice(ids)
        n = DLC[frame_id] if rng.random() < 0.8 else rng.randint(0, 8)
        data = bytearray(rng.randbytes(n))
        if n == DLC[frame_id] and rng.random() < 0.5:
            data[0] = P.frame_crc(frame_id, data[1:])
        outcomes: list[object] = []
        for decode in (P.decode, PC.decode_cantools):
            try:
                outcomes.append(decode(frame_id, bytes(data)))
            except P.ProtocolError as e:
                outcomes.append(type(e))
        assert outcomes[0] == outcomes[1], (hex(frame_id), data.hex())


def test_every_dbc_message_is_covered_and_layout_matches() -> None:
    """The fast path's hard-coded layout is the DBC's: ids, lengths, senders, scales."""
    db = P.load_database()
    assert {m.frame_id for m in db.messages} == ALL_IDS
    for m in db.messages:
        assert m.length == DLC[m.frame_id], m.name
        assert not m.is_extended_frame
        assert m.senders == (["HOST"] if m.frame_id in P.HOST_IDS else ["TARGET"])
        assert sum(s.length for s in m.signals) == 8 * m.length, f"{m.name}: unused bits"
        for s in m.signals:
            assert s.byte_order == "little_endian" and s.comment, s.name
    hb = db.get_message_by_frame_id(P.ID_HEARTBEAT)
    assert dict(hb.get_signal_by_name("hb_mode_request").choices or {}) == {
        m.value: m.name for m in P.Mode
    }
    status = db.get_message_by_frame_id(P.ID_STATUS)
    assert dict(status.get_signal_by_name("st_state").choices or {}) == {
        s.value: s.name for s in P.State
    }
    assert db.version == str(P.PROTOCOL_VERSION)
    assert db.dbc is not None
    assert db.dbc.attributes["ProtocolVersion"].value == P.PROTOCOL_VERSION
    assert db.get_message_by_frame_id(0x100).cycle_time == 1000 // P.CYCLE_HZ


def test_dbc_path_exists_and_import_is_light() -> None:
    assert P.dbc_path().is_file()
    assert P.dbc_path().name == "hexa.dbc"
    import subprocess
    import sys

    code = "import sys, hexa_hil_bridge.protocol; print('cantools' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
