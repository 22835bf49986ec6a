"""ik_service's parameter check (ROS-free): the defaults pass, each rule names its parameter."""

from __future__ import annotations

import math

import pytest

from hexa_kinematics.ik_service_config import PARAMETERS, ConfigError, read_config
from hexa_kinematics.motion import MotionError


def _values(**changes: object) -> dict[str, object]:
    out = {name: p.default for name, p in PARAMETERS.items()}
    out.update(changes)
    return out


def test_the_defaults_pass() -> None:
    cfg = read_config(_values())
    assert cfg.rate == 500.0 and cfg.pose_period == 0.0
    assert cfg.arrival is not None and cfg.arrival.angle_tolerance == pytest.approx(
        math.radians(0.02)
    )
    assert cfg.limits.linear_velocity == 0.05 and cfg.goal_queue_size == 16
    assert read_config(_values(confirm_arrival=False)).arrival is None


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"geometry_file": "/nonexistent/geometry.yaml"}, "geometry_file: no such file"),
        ({"control_rate": 5.0}, r"control_rate = 5.0 must be in \[10, 2000\]"),
        ({"fk_max_jump": 0.0}, "fk_max_jump must be > 0"),
        ({"goal_settle_timeout": 0.0}, "parameter goal_settle_timeout"),
        ({"platform_pose_rate": -1.0}, r"platform_pose_rate = -1.0 must be in \[0, inf\] Hz"),
        ({"platform_pose_rate": 2.0}, "less than twice per goal_feedback_timeout"),
        ({"goal_queue_size": 0}, r"goal_queue_size = 0 must be in \[1, 1000\] goals"),
        (
            {"max_path_poses": 2_000_000},
            r"max_path_poses = 2000000 must be in \[1, 1000000\] poses",
        ),
    ],
)
def test_each_rule_names_its_parameter(changes: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        read_config(_values(**changes))


def test_a_bad_motion_limit_is_a_motion_error_naming_it() -> None:
    with pytest.raises(MotionError, match="linear_velocity': must be > 0"):
        read_config(_values(linear_velocity=-1.0))


def test_a_slow_pose_rate_is_fine_without_arrival_checks() -> None:
    assert read_config(_values(platform_pose_rate=2.0, confirm_arrival=False)).pose_period == 0.5
