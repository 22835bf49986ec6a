"""regress on the golden bags: the unchanged code reproduces them; changed behaviour fails.

The golden bags under test/data are made by ``make golden`` (``python -m hexa_bringup.lockstep
--golden test/data``) from the demo scenario on the simulated target, in lockstep.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hexa_bringup import regress as rg
from hexa_controller.config import ControllerConfig
from hexa_hil_bridge import feedback

DATA = Path(__file__).resolve().parent / "data"
GOLDEN = sorted(DATA.glob("golden_*.mcap"))


def test_there_are_golden_bags_and_each_is_small() -> None:
    names = {p.stem for p in GOLDEN}
    assert {"golden_home_reject", "golden_circle", "golden_tilt", "golden_yaw"} <= names
    for p in GOLDEN:
        assert p.stat().st_size <= 2_000_000, p


@pytest.mark.parametrize("bag", GOLDEN, ids=lambda p: p.stem)
def test_unchanged_code_reproduces_the_golden_bag(bag: Path) -> None:
    rep = rg.regress(bag)
    print(rep.table())
    assert rep.ok, rep.table()
    # Every stage ran and compared something.
    for key in (
        "/hexa/drive_setpoints.position",
        "/hexa/drive_states.position",
        "/hexa/drive_commands.effort",
        "/hexa/goal_status.mismatches",
    ):
        assert rep.fields[key].n > 0, key
    assert rep.fields["/hexa/drive_commands.effort"].max_dev <= 1e-9


def test_a_perturbed_gain_fails_and_names_the_topic(tmp_path: Path) -> None:
    base = ControllerConfig()
    cfg = ControllerConfig.from_mapping({**base.as_ros_params(), "kp": base.axis(0).kp * 1.03})
    rep = rg.regress(DATA / "golden_circle.mcap", controller_config=cfg)
    bad = [k for k, f in rep.fields.items() if not f.ok]
    assert bad == ["/hexa/drive_commands.effort"], rep.table()
    f = rep.fields["/hexa/drive_commands.effort"]
    assert f.first_divergence is not None and f.max_dev > 1e-4
    assert "REGRESSION" in rep.table() and "/hexa/drive_commands.effort" in rep.table()


def test_a_changed_motion_limit_fails_on_the_setpoints() -> None:
    rep = rg.regress(DATA / "golden_yaw.mcap", ik_params={"angular_velocity": 1.2})
    bad = {k for k, f in rep.fields.items() if not f.ok}
    assert "/hexa/drive_setpoints.position" in bad, rep.table()
    assert "/hexa/goal_status.mismatches" in bad  # the accepted duration text changed
    assert "/hexa/drive_states.position" not in bad  # the decoder is untouched


def test_efforts_are_checked_a_changed_payload_fails_on_them(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The golden bags carry the setpoints' efforts (the inverse dynamics with the demo's
    payload): they come again, and an IK core with another payload fails on them (the
    controller stage feeds the recorded efforts forward, so it stays as recorded)."""
    rep = rg.regress(DATA / "golden_tilt.mcap")
    assert rep.fields["/hexa/drive_setpoints.effort"].n > 1000 and rep.ok, rep.table()
    real = rg._dynamics

    def heavier(meta, g):  # type: ignore[no-untyped-def]
        from hexa_kinematics.dynamics import Payload

        model = real(meta, g)
        assert model is not None
        return model.with_payload(Payload.point(3.05, model.inertia.payload.com))

    monkeypatch.setattr(rg, "_dynamics", heavier)
    rep = rg.regress(DATA / "golden_tilt.mcap")
    bad = {k for k, f in rep.fields.items() if not f.ok}
    assert bad == {"/hexa/drive_setpoints.effort"}, rep.table()
    assert rep.fields["/hexa/drive_setpoints.effort"].max_dev > 1e-3


def test_a_changed_codec_fails_on_the_drive_states(monkeypatch: pytest.MonkeyPatch) -> None:
    # the Python feedback path (the reference of the C one) with counts → rad off by 1e-6
    monkeypatch.setenv("HEXA_BRIDGE_PURE", "1")
    monkeypatch.setattr(feedback, "_TWO_PI", feedback._TWO_PI * (1.0 + 1e-6))
    rep = rg.regress(DATA / "golden_home_reject.mcap")
    assert not rep.fields["/hexa/drive_states.position"].ok, rep.table()


def test_cli_exit_codes_and_json(tmp_path: Path) -> None:
    out = tmp_path / "r.json"
    bag = str(DATA / "golden_home_reject.mcap")
    ok = subprocess.run(
        [sys.executable, "-m", "hexa_bringup.regress", bag, "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "PASS" in ok.stdout
    data = json.loads(out.read_text())
    assert data[0]["ok"] is True and {f["topic"] for f in data[0]["fields"]} >= {
        "/hexa/drive_commands",
        "/hexa/drive_states",
        "/hexa/drive_setpoints",
    }
    fail = subprocess.run(
        [sys.executable, "-m", "hexa_bringup.regress", bag, "--ik-param", "linear_velocity=0.01"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    # The home/reject bag has no motion; a limit change alters nothing: still a pass.
    assert fail.returncode == 0, fail.stdout
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(b"\x89MCAP0\r\n" + b"garbage" * 10)
    bad = subprocess.run(
        [sys.executable, "-m", "hexa_bringup.regress", str(broken)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and "cannot read the bag" in bad.stderr, bad.stderr
    arg = subprocess.run(
        [sys.executable, "-m", "hexa_bringup.regress", bag, "--tolerance", "/nope.x=1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert arg.returncode == 2 and "unknown" in arg.stderr


def test_golden_bags_open_in_independent_readers() -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    bag = DATA / "golden_tilt.mcap"
    with AnyReader([bag]) as r:
        n = sum(1 for c, _, raw in r.messages() if r.deserialize(raw, c.msgtype) is not None)
    with bag.open("rb") as fh:
        m = sum(
            1 for _ in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
        )
    assert n == m > 10_000
