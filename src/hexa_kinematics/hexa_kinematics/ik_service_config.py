"""ik_service's parameter schema and the check of its values, ROS-free.

:func:`read_config` turns the node's parameter values into an :class:`IkServiceConfig` or raises
:class:`ConfigError` naming the parameter and the rule; nothing is started before it passes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from hexa_runtime.params import Param, ParameterError

from .dynamics.model import Body, Inertia, Payload, default_inertia_path
from .errors import InertiaError, KinematicsError
from .geometry import Geometry, default_geometry_path
from .goal_outcome import ArrivalConfig
from .motion import MotionLimits

PARAMETERS: dict[str, Param] = {
    "geometry_file": Param("", "geometry YAML (empty: the package's config/geometry.yaml)"),
    "control_rate": Param(500.0, "rate of /hexa/drive_setpoints", "Hz", (10.0, 2000.0)),
    "fk_max_jump": Param(
        0.01, "m: an FK estimate further than this from the last one is a branch jump"
    ),
    "marker_rate": Param(10.0, "Hz: rate of /hexa/markers while subscribed (0: off)"),
    "platform_pose_rate": Param(
        0.0, "most /hexa/platform_pose per second (0: one per drive state)", "Hz", (0.0, math.inf)
    ),
    "diagnostics_period": Param(1.0, "s: period of /diagnostics"),
    "linear_velocity": Param(0.05, "m/s: platform speed limit"),
    "linear_acceleration": Param(0.5, "m/s^2"),
    "linear_jerk": Param(10.0, "m/s^3"),
    "angular_velocity": Param(0.5, "rad/s: platform angular speed limit"),
    "angular_acceleration": Param(5.0, "rad/s^2"),
    "angular_jerk": Param(100.0, "rad/s^3"),
    "drive_velocity": Param(3.0, "rad/s: limit of every drive"),
    "drive_acceleration": Param(40.0, "rad/s^2: limit of every drive"),
    "hold_first_feedback": Param(
        True,
        "until the first goal, hold the pose of the first drive state (its FK), not home, so "
        "the controller can enable wherever the drives are (/hexa/ik_service/hold_measured "
        "does it again while idle)",
    ),
    "plan_in_subprocess": Param(
        True,
        "plan goals in a worker process (planner_pool): planning then does not share this "
        "process's GIL with the 500 Hz setpoint stream (false: in this process's goal thread)",
    ),
    "goal_queue_size": Param(
        16,
        "goals waiting to be planned, at most; a goal that finds the queue full is REJECTED at "
        "once with 'busy'",
        "goals",
        (1, 1000),
    ),
    "confirm_arrival": Param(
        True,
        "a goal SUCCEEDS only when the measured pose (FK of /hexa/drive_states) is within the "
        "tolerance after its last setpoint; false: when its last setpoint is sent (no drives)",
    ),
    "goal_position_tolerance": Param(
        2e-4, "m: measured position within this of the target = reached"
    ),
    "goal_angle_tolerance": Param(
        math.radians(0.02),
        "rad: measured orientation within this of the target = reached",
    ),
    "goal_settle_timeout": Param(
        2.0,
        "s after a goal's last setpoint to get within the tolerance, else ABORTED",
    ),
    "goal_feedback_timeout": Param(
        0.25,
        "s without a drive state while a goal runs, then it is ABORTED (feedback lost)",
    ),
    "max_path_poses": Param(
        20000,
        "poses in one path or trajectory goal, at most; a longer one is REJECTED at once",
        "poses",
        (1, 1_000_000),
    ),
    "inertia_file": Param(
        "", "inertia YAML (empty: the package's config/inertia.yaml); its payload is replaced "
        "by the payload_* parameters"
    ),
    "payload_mass": Param(
        0.0, "kg: the part on the platform (0: none); settable at run time", "kg", (0.0, 1000.0)
    ),
    "payload_com": Param(
        [0.0, 0.0, 0.0], "m: the payload's centre of mass [x, y, z] in hexa_platform"
    ),
    "payload_inertia": Param(
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        "kg·m²: the payload's inertia [ixx, iyy, izz, ixy, ixz, iyz] about its centre of mass",
    ),
    "torque_stretch": Param(
        False,
        "a goal whose drive torques break a limit is slowed down until they fit (false: "
        "REJECTED, naming the drive, the time, the torque and the limit)",
    ),
}

#: The parameters that take effect when set at run time (the node's parameter callback).
RUNTIME_PARAMETERS = ("inertia_file", "payload_mass", "payload_com", "payload_inertia",
                      "torque_stretch")


class ConfigError(KinematicsError):
    """A parameter of the node is invalid (the message names it and the rule)."""


@dataclass(frozen=True)
class IkServiceConfig:
    """The checked parameters that need more than a type (the rest are read as they are)."""

    geometry: Geometry
    limits: MotionLimits
    rate: float  #: Hz, control_rate
    arrival: ArrivalConfig | None  #: None: confirm_arrival is off
    pose_period: float  #: s between /hexa/platform_pose messages (0: one per drive state)
    goal_queue_size: int
    max_path_poses: int
    inertia: Inertia  #: inertia_file with the payload_* parameters
    torque_stretch: bool


def read_config(value: Mapping[str, Any]) -> IkServiceConfig:
    """Check the parameter values (every key of :data:`PARAMETERS`)."""
    path = value["geometry_file"] or str(default_geometry_path())
    if not Path(path).is_file():
        raise ConfigError(f"parameter geometry_file: no such file {path!r}")
    geometry = Geometry.from_yaml(path)  # GeometryError names the key and the rule
    for name, p in PARAMETERS.items():  # the ranges (ROS checks them too, on declare and set)
        try:
            p.check(name, value[name])
        except ParameterError as exc:
            raise ConfigError(str(exc)) from None
    rate = float(value["control_rate"])
    if not float(value["fk_max_jump"]) > 0:
        raise ConfigError("parameter fk_max_jump must be > 0 m")
    limit_names = [f.name for f in fields(MotionLimits)]
    limits = MotionLimits.from_mapping({k: float(value[k]) for k in limit_names if k in value})
    arrival = None
    if value["confirm_arrival"]:
        try:
            arrival = ArrivalConfig(
                position_tolerance=value["goal_position_tolerance"],
                angle_tolerance=value["goal_angle_tolerance"],
                settle_timeout=value["goal_settle_timeout"],
                feedback_timeout=value["goal_feedback_timeout"],
            )
        except ValueError as exc:
            raise ConfigError(f"parameter goal_{exc}") from None
    pose_rate = float(value["platform_pose_rate"])
    pose_period = 1.0 / pose_rate if pose_rate > 0.0 else 0.0
    if arrival is not None and 2.0 * pose_period > arrival.feedback_timeout:
        raise ConfigError(
            f"parameter platform_pose_rate = {pose_rate} Hz measures the pose less than twice "
            f"per goal_feedback_timeout ({arrival.feedback_timeout:g} s): goals "
            "would end as feedback lost; raise it (or 0: every drive state)"
        )
    queue_size = int(value["goal_queue_size"])
    max_poses = int(value["max_path_poses"])
    return IkServiceConfig(
        geometry, limits, rate, arrival, pose_period, queue_size, max_poses,
        read_inertia(value), bool(value["torque_stretch"]),
    )  # fmt: skip


def read_inertia(value: Mapping[str, Any]) -> Inertia:
    """The inertia of ``inertia_file`` with the payload of ``payload_mass``, ``payload_com``
    and ``payload_inertia``; ConfigError names the parameter and the rule."""
    path = value["inertia_file"] or str(default_inertia_path())
    if not Path(path).is_file():
        raise ConfigError(f"parameter inertia_file: no such file {path!r}")
    try:
        inertia = Inertia.from_yaml(path)
    except InertiaError as exc:
        raise ConfigError(f"parameter inertia_file: {exc}") from None
    data = {k: value[f"payload_{k}"] for k in ("mass", "com", "inertia")}
    for k, v in data.items():
        if isinstance(v, (list, tuple)) and any(isinstance(x, bool) for x in v):
            raise ConfigError(f"parameter payload_{k}: must be numbers, got {list(v)!r}")
    try:
        body = Body.from_mapping(data, "payload")
    except InertiaError as exc:
        raise ConfigError(f"parameter {exc.key.replace('.', '_')}: {exc.rule}") from None
    if not body.mass <= PARAMETERS["payload_mass"].range[1]:  # type: ignore[index]
        raise ConfigError(f"parameter payload_mass = {body.mass} must be in "
                          f"{PARAMETERS['payload_mass'].range_text()}")
    return inertia.with_payload(Payload(body.mass, body.com, body.inertia))
