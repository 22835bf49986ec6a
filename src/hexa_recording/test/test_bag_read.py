"""hexa_recording.bag_read and .analysis against the golden bags (real MCAP files) and bad input."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from hexa_recording import RecordingError
from hexa_recording.analysis import bag_counts, drive_series, track
from hexa_recording.bag_read import (
    BagReadError,
    header_stamp,
    joint_values,
    read_bag,
    recorded_parameters,
)
from hexa_runtime.joints import JOINT_NAMES

GOLDEN = Path(__file__).resolve().parents[3] / "test" / "data" / "golden_circle.mcap"


def test_read_bag_decodes_every_message_and_the_metadata() -> None:
    recs, meta = read_bag(GOLDEN)
    topics = {r.topic for r in recs}
    assert {"/hexa/drive_setpoints", "/hexa/drive_states", "/hexa/drive_commands"} <= topics
    assert meta["producer"] == "hexa_bringup.lockstep" and meta["protocol_version"] == "2"
    states = [r for r in recs if r.topic == "/hexa/drive_states"]
    assert len(states) > 1000
    q = joint_values(states[-1].msg, "position")
    assert q is not None and len(q) == 6 and all(math.isfinite(v) for v in q)
    stamps = [header_stamp(r.msg.header) for r in states]
    assert stamps == sorted(stamps)


def test_joint_values_puts_the_drives_in_order_and_refuses_other_names() -> None:
    names = list(reversed(JOINT_NAMES))
    msg = SimpleNamespace(name=names, position=[float(i) for i in range(6)], velocity=[])
    assert joint_values(msg, "position") == [5.0, 4.0, 3.0, 2.0, 1.0, 0.0]
    assert joint_values(msg, "velocity") == []
    msg.name = ["x"] + names[1:]
    assert joint_values(msg, "position") is None


def test_recorded_parameters_decode_the_json_values() -> None:
    meta = {"parameters:/controller": '{"kp": "[165.0]", "rate_hz": "500.0"}'}
    assert recorded_parameters(meta, "/controller") == {"kp": [165.0], "rate_hz": 500.0}
    assert recorded_parameters(meta, "/ik_service") == {}


def test_a_file_that_is_no_bag_is_a_clear_error(tmp_path: Path) -> None:
    bad = tmp_path / "not_a_bag.mcap"
    bad.write_bytes(b"hello, not an mcap file")
    with pytest.raises(BagReadError, match="not_a_bag.mcap: cannot read the bag"):
        read_bag(bad)
    with pytest.raises(RecordingError):  # the package's root, and a ValueError
        read_bag(tmp_path / "missing.mcap")
    assert issubclass(BagReadError, ValueError)


def test_tracking_of_a_golden_bag_is_within_the_demo_bounds() -> None:
    sp_t, sp_q, st_t, st_q = drive_series(GOLDEN)
    assert sp_q.shape[1] == 6 and st_q.shape == (len(st_t), 6)
    tr = track(GOLDEN, -math.inf, math.inf)
    assert tr is not None and tr.fk_failures == 0
    tracking, pose = tr.figures()
    assert 0.0 < max(tracking["rms_mrad"]) < 0.5  # the demo's bound per drive
    assert 0.0 < pose["angle_rms_deg"] < 0.02 and 0.0 < pose["position_rms_mm"] < 0.2
    # the error is the setpoint interpolated at each state's stamp minus the state
    k = len(st_t) // 2
    want = np.interp(st_t[k], sp_t, sp_q[:, 0]) - st_q[k, 0]
    assert tr.err[k, 0] == pytest.approx(want, abs=1e-12)


def test_bag_counts_reads_the_summary(tmp_path: Path) -> None:
    (tmp_path / "b.mcap").write_bytes(GOLDEN.read_bytes())
    counts = bag_counts(tmp_path)
    assert counts["b.mcap"]["messages"]["/hexa/drive_states"] > 1000
