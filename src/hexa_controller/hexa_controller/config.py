"""Gains, limits and supervision thresholds of the hexa controller, from YAML (ROS-free).

The file is a ROS parameter file (``config/controller.yaml``)::

    controller:
      ros__parameters:
        kp: 165.0                 # a scalar: the same for all six drives
        effort_limit: [9, 9, 9, 9, 9, 9]   # or a list of six, drive order A1, B1, ..., B3

:meth:`ControllerConfig.from_yaml` accepts that layout (any node name, or ``/**``) or a plain
mapping of the same keys. Unknown keys are errors (they are typos); every value is checked
(finite, in its range, the right length) and a bad value raises :class:`ControllerConfigError`
naming the key and the rule. Units: rad, rad/s, rad/s², N·m, s. The meaning of each key is in
``config/controller.yaml`` and in :class:`ControllerConfig`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from hexa_runtime.yaml_config import check_mapping, read_yaml

NUM_AXES = 6

__all__ = ["NUM_AXES", "AxisGains", "ControllerConfig", "ControllerConfigError"]


class ControllerConfigError(ValueError):
    """A controller parameter is unknown, malformed or out of range."""


@dataclass(frozen=True)
class AxisGains:
    """Gains and limits of one drive's loop (see :mod:`hexa_controller.control`)."""

    kp: float = 165.0  # N·m/rad
    ki: float = 190.0  # N·m/(rad·s)
    kd: float = 4.65  # N·m·s/rad, on the measured rate (not on the error)
    kv: float = 4.70  # N·m·s/rad, velocity feedforward (kd + viscous friction b)
    ka: float = 0.0378  # kg·m² (N·m per rad/s²), acceleration feedforward (J - kd·1.5 ms)
    friction_ff: float = 0.06  # N·m, Coulomb friction feedforward · sign(v_sp)
    friction_ff_band: float = 0.003  # rad/s, |v_sp| at which the Coulomb term reaches full size
    derivative_tau: float = 0.0005  # s, first-order filter of the derivative term (0: none)
    effort_limit: float = 9.0  # N·m, output saturation (the drive saturates at 10)
    slew_limit: float = 3000.0  # N·m/s, rate limit of the output
    integrator_limit: float = 2.0  # N·m, bound of the integral term ki·∫e
    #: kg·m², the drive inertia that ka includes; with effort feedforward (the setpoints'
    #: efforts carry the whole mechanism's inertia) it is taken out: (ka - ff_inertia)·a_sp
    ff_inertia: float = 0.0448

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ControllerConfigError(f"{f.name}: must be a finite number, got {v!r}")
            if v < 0.0:
                raise ControllerConfigError(f"{f.name}: must be >= 0, got {v!r}")
        for name in ("effort_limit", "slew_limit", "friction_ff_band"):
            if getattr(self, name) <= 0.0:
                raise ControllerConfigError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        if self.effort_limit > 12.0:
            raise ControllerConfigError(
                f"effort_limit: {self.effort_limit} N·m exceeds the target's 12 N·m "
                "(commands beyond it are rejected there)"
            )
        if self.integrator_limit > self.effort_limit:
            raise ControllerConfigError(
                f"integrator_limit ({self.integrator_limit}) must be <= effort_limit "
                f"({self.effort_limit})"
            )


_AXIS_KEYS = tuple(f.name for f in fields(AxisGains))
_DERIVATIVE_SOURCES = ("velocity", "position")


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the control core needs. Per-axis values are tuples of six (drive order)."""

    kp: tuple[float, ...] = (AxisGains.kp,) * NUM_AXES
    ki: tuple[float, ...] = (AxisGains.ki,) * NUM_AXES
    kd: tuple[float, ...] = (AxisGains.kd,) * NUM_AXES
    kv: tuple[float, ...] = (AxisGains.kv,) * NUM_AXES
    ka: tuple[float, ...] = (AxisGains.ka,) * NUM_AXES
    friction_ff: tuple[float, ...] = (AxisGains.friction_ff,) * NUM_AXES
    friction_ff_band: tuple[float, ...] = (AxisGains.friction_ff_band,) * NUM_AXES
    derivative_tau: tuple[float, ...] = (AxisGains.derivative_tau,) * NUM_AXES
    effort_limit: tuple[float, ...] = (AxisGains.effort_limit,) * NUM_AXES
    slew_limit: tuple[float, ...] = (AxisGains.slew_limit,) * NUM_AXES
    integrator_limit: tuple[float, ...] = (AxisGains.integrator_limit,) * NUM_AXES
    ff_inertia: tuple[float, ...] = (AxisGains.ff_inertia,) * NUM_AXES
    #: "velocity": the drive's measured velocity (sampled on the target, free of host jitter);
    #: "position": backward difference of the measured position over dt.
    derivative_source: str = "velocity"
    rate_hz: float = 500.0  #: Hz, loop rate of the node (the core takes dt per call)
    enable_max_following_error: float = 0.01  #: rad, |setpoint - position| allowed to enable
    max_following_error: float = 0.2  #: rad, beyond it while enabled: FAULT
    max_setpoint_step: float = 0.15  #: rad, setpoint change per cycle beyond it: FAULT
    #: s, older feedback is stale (10 cycles: an outside node publishing from Python at 400 Hz
    #: had gaps of 4 ms at p99; the 10 ms of before faulted it at once)
    feedback_max_age: float = 0.020
    feedback_stale_cycles: int = 15  #: consecutive stale cycles while enabled: FAULT (50 ms)
    setpoint_max_age: float = 0.05  #: s, older setpoints: hold the last setpoint, v = a = 0
    enable_timeout: float = 0.5  #: s, ENABLING gives up (DISABLED) without fresh feedback
    #: Predict the measured positions and the setpoint forward by their ages with their
    #: velocities (q + qdot age, q_sp + v_sp age): the host's delivery delay is taken out of the
    #: loop. Ages of 0 (lockstep) change nothing.
    latency_compensation: bool = False
    #: With stamps on both inputs, take the position error against the setpoint *at the
    #: feedback's sample time*: q_sp + v_sp·s + a_sp·s²/2 with s = t_feedback - t_setpoint
    #: (clamped to ±setpoint_max_age). A delay of the feedback then no longer shows up as a
    #: following error of v·delay. Without stamps (or with latency_compensation) it does nothing.
    align_setpoint: bool = True
    #: Without accelerations in the setpoints, derive them from consecutive setpoints (the
    #: change of velocity over the change of stamp), so the acceleration feedforward ka acts.
    setpoint_acceleration_from_velocity: bool = True
    #: Add the setpoints' efforts (N·m, the inverse dynamics of the motion, from ik_service) to
    #: the output as torque feedforward, with (ka - ff_inertia)·a_sp in place of ka·a_sp.
    effort_feedforward: bool = True

    def __post_init__(self) -> None:
        for name in _AXIS_KEYS:
            v = getattr(self, name)
            if not isinstance(v, tuple) or len(v) != NUM_AXES:
                raise ControllerConfigError(f"{name}: need six values, got {v!r}")
        for k in range(NUM_AXES):
            try:
                self.axis(k)
            except ControllerConfigError as exc:
                raise ControllerConfigError(f"axis {k}: {exc}") from None
        if self.derivative_source not in _DERIVATIVE_SOURCES:
            raise ControllerConfigError(
                f"derivative_source: must be one of {_DERIVATIVE_SOURCES}, "
                f"got {self.derivative_source!r}"
            )
        rules: tuple[tuple[str, float, float], ...] = (
            ("rate_hz", 1.0, 10000.0),
            ("enable_max_following_error", 1e-6, 1.0),
            ("max_following_error", 1e-6, 10.0),
            ("max_setpoint_step", 1e-6, 10.0),
            ("feedback_max_age", 1e-6, 10.0),
            ("setpoint_max_age", 1e-6, 100.0),
            ("enable_timeout", 1e-6, 100.0),
        )
        for name, lo, hi in rules:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
                raise ControllerConfigError(
                    f"{name}: must be a number in [{lo:g}, {hi:g}], got {v!r}"
                )
        flags = (
            "latency_compensation",
            "align_setpoint",
            "setpoint_acceleration_from_velocity",
            "effort_feedforward",
        )
        for flag in flags:
            if not isinstance(getattr(self, flag), bool):
                raise ControllerConfigError(
                    f"{flag}: must be true or false, got {getattr(self, flag)!r}"
                )
        n = self.feedback_stale_cycles
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 1000:
            raise ControllerConfigError(
                f"feedback_stale_cycles: must be an integer 1..1000, got {n!r}"
            )
        if self.enable_max_following_error >= self.max_following_error:
            raise ControllerConfigError(
                "enable_max_following_error must be smaller than max_following_error"
            )

    def axis(self, k: int) -> AxisGains:
        """The gains of drive ``k`` (0..5)."""
        return AxisGains(**{name: getattr(self, name)[k] for name in _AXIS_KEYS})

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None) -> ControllerConfig:
        """Build from a mapping of parameters (per-axis keys: a number or a list of six)."""
        if data is None:
            return cls()
        known = {f.name for f in fields(cls)}
        check_mapping(data, known, ControllerConfigError, what="parameters")
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            kwargs[key] = _per_axis(key, value) if key in _AXIS_KEYS else value
        return cls(**kwargs)

    @classmethod
    def from_ros_params(
        cls, data: Mapping[str, Any] | None, node: str = "controller"
    ) -> ControllerConfig:
        """From a parsed ROS parameter file: ``{node or "/**": {"ros__parameters": {...}}}``."""
        if data is None:
            return cls()
        if not isinstance(data, Mapping):
            raise ControllerConfigError(f"<root>: must be a mapping, got {type(data).__name__}")
        for name in (node, f"/{node}", "/**"):
            section = data.get(name)
            if isinstance(section, Mapping) and "ros__parameters" in section:
                return cls.from_mapping(section["ros__parameters"])
        if any(isinstance(v, Mapping) and "ros__parameters" in v for v in data.values()):
            raise ControllerConfigError(f"no section {node!r} (or '/**') with ros__parameters")
        return cls.from_mapping(data)

    @classmethod
    def from_yaml(cls, path: str | Path, node: str = "controller") -> ControllerConfig:
        """Load a YAML file: a ROS parameter file (section ``node``) or a plain mapping."""
        path = Path(path)
        data = read_yaml(path, ControllerConfigError)
        try:
            return cls.from_ros_params(data, node)
        except ControllerConfigError as exc:
            raise ControllerConfigError(f"{path}: {exc}") from None

    def as_ros_params(self) -> dict[str, Any]:
        """The parameters as plain values (lists for the per-axis ones), e.g. to declare them."""
        return {
            f.name: list(getattr(self, f.name)) if f.name in _AXIS_KEYS else getattr(self, f.name)
            for f in fields(self)
        }


def _per_axis(key: str, value: Any) -> tuple[float, ...]:
    if isinstance(value, bool):
        raise ControllerConfigError(f"{key}: must be a number or a list of six, got {value!r}")
    if isinstance(value, (int, float)):
        return (float(value),) * NUM_AXES
    if isinstance(value, Sequence) and not isinstance(value, str):
        if len(value) != NUM_AXES:
            raise ControllerConfigError(f"{key}: need six values (A1..B3), got {len(value)}")
        out = []
        for v in value:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ControllerConfigError(f"{key}: {v!r} is not a number")
            out.append(float(v))
        return tuple(out)
    raise ControllerConfigError(f"{key}: must be a number or a list of six, got {value!r}")
