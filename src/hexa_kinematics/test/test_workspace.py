"""Tests of the workspace analysis (hexa_kinematics.workspace), run in --quick mode.

Expected values come from reasoning independent of the code under test where possible:
closed-form bounds of docs/mechanism.md, the scalar (pure-Python) inverse kinematics instead of
the batch one, and symmetry arguments.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hexa_kinematics import Geometry, Pose, UnreachableError, condition_number, inverse
from hexa_kinematics.workspace import FILES, constant_orientation_workspace, main

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
QUICK_RESOLUTION = 0.006


def _reachable(g: Geometry, pose: Pose) -> bool:
    try:
        inverse(g, pose)
    except UnreachableError:
        return False
    return True


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("workspace")
    assert main(["--quick", "--out", str(out)]) == 0
    return out, json.loads((out / "workspace.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def geometry() -> Geometry:
    return Geometry.default()


def test_json_has_the_keys(run: tuple[Path, dict[str, Any]], geometry: Geometry) -> None:
    _, r = run
    for key in (
        "geometry",
        "resolution_m",
        "run_time_s",
        "home_inside",
        "volume_m3",
        "volume_l",
        "z_range_m",
        "x_extent_at_home_height_m",
        "y_extent_at_home_height_m",
        "bounding_box_m",
        "box_clipped",
        "box_check",
        "max_roll_deg_at_home",
        "max_pitch_deg_at_home",
        "max_tilt_deg_at_home",
        "condition_number_at_home",
        "yaw_full_turn_at_home",
        "files",
    ):
        assert key in r, key
    assert r["geometry"] == geometry.to_mapping()
    assert r["resolution_m"] == QUICK_RESOLUTION
    assert r["run_time_s"] > 0.0
    assert r["volume_l"] == pytest.approx(r["volume_m3"] * 1e3)


def test_home_inside_and_volume_positive(run: tuple[Path, dict[str, Any]]) -> None:
    _, r = run
    assert r["home_inside"] is True
    assert r["volume_m3"] > 0.0
    bb = r["bounding_box_m"]
    assert bb["x"][0] < 0.0 < bb["x"][1] and bb["y"][0] < 0.0 < bb["y"][1]


def test_z_range_on_axis_matches_the_carriage_gap_bound(
    run: tuple[Path, dict[str, Any]], geometry: Geometry
) -> None:
    """On the axis, level: every vertex is at d = a/sqrt(3) from the centre and the neighbour
    gaps alternate 2 gamma - 120 deg and 240 deg - 2 gamma, so the 15 deg gap allows
    gamma in [67.5, 112.5] deg; cos gamma = (R^2 + d^2 - l^2 + z^2) / (2 R d) gives z."""
    _, r = run
    R, rod, a = 0.25, 0.35, 0.20
    d = a / math.sqrt(3.0)
    home_z = math.sqrt(rod**2 - R**2 - a**2 / 3.0)

    def z_at(gamma_deg: float) -> float:
        return math.sqrt(2 * R * d * math.cos(math.radians(gamma_deg)) - R**2 - d**2 + rod**2)

    z_lo, z_hi = z_at(112.5), z_at(67.5)
    # The 80 deg joint cone is not what binds there (rods are < 64 deg from vertical).
    assert math.degrees(math.acos(z_lo / rod)) < 80.0
    lo, hi = r["z_range_m"]
    assert lo < home_z < hi
    assert r["home_height_m"] == pytest.approx(home_z, abs=1e-9)
    assert lo == pytest.approx(z_lo, abs=1e-4)
    assert hi == pytest.approx(z_hi, abs=1e-4)
    # The voxel bounding box in z spans the axis range (to within a grid step).
    bz = r["bounding_box_m"]["z"]
    assert bz[0] <= lo + QUICK_RESOLUTION and bz[1] >= hi - QUICK_RESOLUTION


def test_extents_at_home_height_checked_with_scalar_ik(
    run: tuple[Path, dict[str, Any]], geometry: Geometry
) -> None:
    _, r = run
    h = geometry.home_height
    x0, x1 = r["x_range_through_home_m"]
    y0, y1 = r["y_range_through_home_m"]
    # Mirror symmetry of the mechanism about the yz plane: the x range is symmetric.
    assert x0 == pytest.approx(-x1, abs=1e-5)
    for x, y in ((x0, 0.0), (x1, 0.0), (0.0, y0), (0.0, y1)):
        inside = Pose((0.999 * x, 0.999 * y, h))
        outside = Pose((1.01 * x, 1.01 * y, h))
        assert _reachable(geometry, inside) and not _reachable(geometry, outside)
    ex, ey = r["x_extent_at_home_height_m"], r["y_extent_at_home_height_m"]
    assert ex[0] <= x0 + 0.013 and ex[1] >= x1 - 0.013  # quick maps use 12 mm cells
    assert ey[0] <= y0 + 0.013 and ey[1] >= y1 - 0.013


def test_max_roll_and_tilt_at_home(run: tuple[Path, dict[str, Any]], geometry: Geometry) -> None:
    _, r = run
    h = geometry.home_height
    roll = r["max_roll_deg_at_home"]
    pitch = r["max_pitch_deg_at_home"]
    assert 20.0 < roll < 60.0
    assert 15.0 < pitch < 60.0
    # Check the reported limits with the scalar IK: a bit less is reachable for both signs,
    # a bit more is not for at least one sign.
    for value, rpy in ((roll, (1, 0, 0)), (pitch, (0, 1, 0))):
        for sign in (1.0, -1.0):
            t = math.radians(sign * (value - 0.2))
            assert _reachable(geometry, Pose.from_rpy(0, 0, h, t * rpy[0], t * rpy[1], 0))
        over = [
            _reachable(geometry, Pose.from_rpy(0, 0, h, t * rpy[0], t * rpy[1], 0))
            for t in (math.radians(value + 0.5), math.radians(-(value + 0.5)))
        ]
        assert not all(over)
    # Tilting about every axis includes the x (roll) and y (pitch) axes.
    assert r["max_tilt_deg_at_home"] <= min(roll, pitch) + 0.05
    assert r["max_tilt_deg_at_home"] > 10.0
    # Every sampled tilt axis is reachable just below the reported all-direction limit.
    t = math.radians(r["max_tilt_deg_at_home"] - 0.2)
    n = r["tilt_azimuths"]
    assert n >= 24
    for k in range(n):
        al = 2 * math.pi * k / n
        q = (math.cos(al) * math.sin(t / 2), math.sin(al) * math.sin(t / 2), 0.0, math.cos(t / 2))
        assert _reachable(geometry, Pose((0.0, 0.0, h), q))


def test_yaw_full_turn_at_home(run: tuple[Path, dict[str, Any]]) -> None:
    """The ring is rotationally symmetric: a yaw turn at home shifts all six drives equally."""
    _, r = run
    assert r["yaw_full_turn_at_home"] is True
    assert r["yaw_feasible_samples_at_home"] == r["yaw_samples_at_home"] == 360
    assert r["yaw_drive_travel_deg_at_home"] == pytest.approx([359.0] * 6, abs=1e-6)


def test_condition_number_at_home(run: tuple[Path, dict[str, Any]], geometry: Geometry) -> None:
    _, r = run
    expected = condition_number(geometry, geometry.home_pose())  # scalar path, jacobian.py
    assert r["condition_number_at_home"] == pytest.approx(expected, rel=1e-9)
    stats = r["condition_number_on_home_section"]
    assert 1.0 <= stats["min"] <= r["condition_number_at_home"] <= stats["max"]


def test_pngs_written(run: tuple[Path, dict[str, Any]]) -> None:
    out, r = run
    for name in FILES:
        data = (out / name).read_bytes()
        assert data[:8] == PNG_SIGNATURE, name
        assert len(data) > 5000, name  # not an empty canvas
        assert name in r["files"]


def test_box_not_clipped_and_clipping_is_detected(
    run: tuple[Path, dict[str, Any]], geometry: Geometry
) -> None:
    _, r = run
    assert r["box_clipped"] is False
    assert r["box_boundary_feasible_voxels"] == 0
    # The workspace reaches |x| > 40 mm at home height: a +-30 mm box must be reported clipped.
    small = constant_orientation_workspace(geometry, QUICK_RESOLUTION, half_width=0.03)
    assert small.clipped


def test_volume_converges_and_matches_monte_carlo(
    run: tuple[Path, dict[str, Any]], geometry: Geometry
) -> None:
    _, r = run
    coarse = constant_orientation_workspace(geometry, 0.008).volume_m3
    finer = constant_orientation_workspace(geometry, 0.004).volume_m3
    assert finer == pytest.approx(coarse, rel=0.15)
    assert r["volume_m3"] == pytest.approx(finer, rel=0.15)
    # Independent estimate: uniform samples in the bounding box, scalar IK.
    bb = r["bounding_box_m"]
    pad = QUICK_RESOLUTION
    lo = np.array([bb["x"][0], bb["y"][0], bb["z"][0]]) - pad
    hi = np.array([bb["x"][1], bb["y"][1], bb["z"][1]]) + pad
    rng = np.random.default_rng(12345)
    pts = lo + (hi - lo) * rng.random((4000, 3))
    hits = sum(_reachable(geometry, Pose(tuple(p))) for p in pts)
    mc = hits / len(pts) * float(np.prod(hi - lo))
    assert r["volume_m3"] == pytest.approx(mc, rel=0.15)


def test_geometry_option_without_joint_cone(tmp_path: Path) -> None:
    """the design's first rough scan (no joint cone limit) found roll up to about 39 deg at home."""
    cfg = tmp_path / "geometry.yaml"
    cfg.write_text(
        "ring_radius: 0.25\nrod_length: 0.35\nplatform_side: 0.20\n"
        "min_carriage_gap_deg: 15.0\njoint_cone_limit_deg: null\n",
        encoding="utf-8",
    )
    out = tmp_path / "out"
    assert main(["--quick", "--out", str(out), "--geometry", str(cfg)]) == 0
    r = json.loads((out / "workspace.json").read_text(encoding="utf-8"))
    assert r["geometry"]["joint_cone_limit_deg"] is None
    assert r["max_roll_deg_at_home"] == pytest.approx(39.0, abs=1.5)


def test_bad_geometry_file_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("ring_radius: 0.25\nrod_length: 0.1\nplatform_side: 0.2\n", encoding="utf-8")
    assert main(["--quick", "--out", str(tmp_path / "o"), "--geometry", str(cfg)]) == 2
    assert "rod_length" in capsys.readouterr().err
