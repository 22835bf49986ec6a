"""Geometry: defaults, YAML loading and validation messages."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import hexa_kinematics as hk

CONFIG = Path(__file__).resolve().parents[1] / "config" / "geometry.yaml"


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "g.yaml"
    p.write_text(text)
    return p


GOOD = "ring_radius: 0.25\nrod_length: 0.35\nplatform_side: 0.20\n"


def test_default_matches_design(geometry: hk.Geometry) -> None:
    assert geometry.ring_radius == 0.25
    assert geometry.rod_length == 0.35
    assert geometry.platform_side == 0.20
    assert math.isclose(geometry.min_carriage_gap, math.radians(15.0))
    # docs/mechanism.md: home height sqrt(l^2 - R^2 - a^2/3) ~ 0.21602 m
    assert math.isclose(
        geometry.home_height, math.sqrt(0.35**2 - 0.25**2 - 0.2**2 / 3), rel_tol=1e-15
    )
    assert abs(geometry.home_height - 0.21602) < 1e-5


def test_config_file_is_the_default() -> None:
    assert hk.Geometry.from_yaml(CONFIG) == hk.Geometry.default()


def test_yaml_round_trip(tmp_path: Path) -> None:
    import yaml

    g = hk.Geometry(ring_radius=0.3, rod_length=0.42, platform_side=0.18, joint_cone_limit=None)
    p = write(tmp_path, yaml.safe_dump(g.to_mapping()))
    assert hk.Geometry.from_yaml(p) == g


@pytest.mark.parametrize(
    ("text", "key", "words"),
    [
        ("rod_length: 0.35\nplatform_side: 0.2\n", "ring_radius", "missing"),
        (GOOD.replace("0.35", "-0.35"), "rod_length", "> 0"),
        (GOOD.replace("0.25", "0"), "ring_radius", "> 0"),
        (GOOD.replace("0.20", ".nan"), "platform_side", "finite"),
        (GOOD.replace("0.20", "'wide'"), "platform_side", "number"),
        (GOOD + "rod_lenght: 0.3\n", "rod_lenght", "unknown key"),
        (GOOD.replace("0.35", "0.26"), "rod_length", "no reachable home"),
        (GOOD + "min_carriage_gap_deg: 75\n", "min_carriage_gap_deg", "[0, 60)"),
        (GOOD + "joint_cone_limit_deg: 30\n", "joint_cone_limit_deg", "home pose is not reachable"),
        (GOOD + "drive_limits_deg: [[0, 1]]\n", "drive_limits_deg", "six"),
        (
            GOOD + "drive_limits_deg: " + str([[-10, 10]] * 6) + "\n",
            "drive_limits_deg",
            "home pose is not reachable",
        ),
    ],
)
def test_bad_file_names_key_and_rule(tmp_path: Path, text: str, key: str, words: str) -> None:
    p = write(tmp_path, text)
    with pytest.raises(hk.GeometryError) as info:
        hk.Geometry.from_yaml(p)
    assert info.value.key == key
    assert words in str(info.value)
    assert str(p) in str(info.value)
    assert isinstance(info.value, ValueError)


def test_unreadable_and_empty_files(tmp_path: Path) -> None:
    with pytest.raises(hk.GeometryError, match="cannot read"):
        hk.Geometry.from_yaml(tmp_path / "nope.yaml")
    with pytest.raises(hk.GeometryError, match="empty"):
        hk.Geometry.from_yaml(write(tmp_path, ""))
    with pytest.raises(hk.GeometryError, match="not valid YAML"):
        hk.Geometry.from_yaml(write(tmp_path, "ring_radius: [0.25\n"))


def test_drive_limits_in_degrees_are_converted(tmp_path: Path) -> None:
    limits = [[150, 210], [-30, 30], [270, 330], [90, 150], [30, 90], [210, 270]]
    g = hk.Geometry.from_yaml(write(tmp_path, GOOD + f"drive_limits_deg: {limits}\n"))
    assert g.drive_limits is not None
    assert math.isclose(g.drive_limits[0][0], math.radians(150))


def test_to_mapping_gives_clean_degrees() -> None:
    m = hk.Geometry.default().to_mapping()
    assert m["min_carriage_gap_deg"] == 15.0
    assert m["joint_cone_limit_deg"] == 80.0
