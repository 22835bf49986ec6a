"""Motion limits, the planner's constants and the error it raises."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import KinematicsError

FloatArray = npt.NDArray[np.float64]

#: A segment's duration is stretched at most this many times its kinematic minimum for the drive
#: limits; beyond it the motion is rejected.
MAX_STRETCH = 8.0
#: Motions needing more samples than this are rejected (protects the node from absurd goals).
MAX_SAMPLES = 2_000_000
#: Relative tolerance of the limit checks inside the planner (round-off only).
LIMIT_TOLERANCE = 1e-9
#: Time step (s) of the central differences that give the drive velocities.
_H = 1e-5
#: Below this a segment has no length (m) or no rotation (rad).
_ZERO = 1e-12

# Peaks of the quintic s(u) derivatives on [0, 1].
_S1_MAX = 15.0 / 8.0
_S2_MAX = 10.0 / math.sqrt(3.0)
_S3_MAX = 60.0


class MotionError(KinematicsError):
    """A motion is rejected: its message says what was wrong and where.

    ``key`` names the limit or argument concerned (e.g. ``"linear_velocity"``, ``"drive_b2"``)
    when there is one; ``waypoint`` is the 1-based waypoint index (``None`` for a single goal);
    ``time`` the time (s, from the motion start) of the offending sample, if any.
    """

    def __init__(
        self,
        message: str,
        *,
        key: str | None = None,
        waypoint: int | None = None,
        time: float | None = None,
    ) -> None:
        self.key = key
        self.waypoint = waypoint
        self.time = time
        super().__init__(message)


# --------------------------------------------------------------------------------------- limits
@dataclass(frozen=True)
class MotionLimits:
    """Limits of a motion, SI units. Every value must be finite and > 0."""

    linear_velocity: float = 0.05
    """Largest platform speed ``|v|`` (m/s)."""
    linear_acceleration: float = 0.5
    """Largest platform acceleration ``|dv/dt|`` (m/s^2)."""
    linear_jerk: float = 10.0
    """Largest platform jerk ``|d^2v/dt^2|`` (m/s^3)."""
    angular_velocity: float = 0.5
    """Largest platform angular speed ``|omega|`` (rad/s, base frame)."""
    angular_acceleration: float = 5.0
    """Largest ``|d omega/dt|`` (rad/s^2, base frame)."""
    angular_jerk: float = 100.0
    """Largest ``|d^2 omega/dt^2|`` (rad/s^3, base frame)."""
    drive_velocity: float = 3.0
    """Largest rate of each drive angle (rad/s, per drive)."""
    drive_acceleration: float = 40.0
    """Largest acceleration of each drive angle (rad/s^2, per drive)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _positive_limit(f.name, getattr(self, f.name)))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> MotionLimits:
        """Build from a mapping of some of the field names (the rest keep their defaults).

        An unknown key, a non-number, a non-finite or a non-positive value raises
        :class:`MotionError` naming the key and the rule.
        """
        if not isinstance(data, Mapping):
            raise MotionError(f"motion limits must be a mapping of keys, got {type(data).__name__}")
        names = [f.name for f in fields(cls)]
        for key in data:
            if key not in names:
                raise MotionError(
                    f"motion limit '{key}': unknown key; allowed keys are {', '.join(names)}",
                    key=str(key),
                )
        return cls(**{k: _positive_limit(k, v) for k, v in data.items()})

    def scaled(self, factor: float) -> MotionLimits:
        """The limits of the same motions run ``1 / factor`` times slower (``factor`` in
        (0, 1]): velocities times ``factor``, accelerations times its square, jerks times its
        cube, so a rest-to-rest motion planned with them takes ``1 / factor`` times as long."""
        k = float(factor)
        if not 0.0 < k <= 1.0:
            raise MotionError(f"scaling factor must be in (0, 1], got {factor!r}", key="scaling")
        power = {"velocity": 1, "acceleration": 2, "jerk": 3}
        return MotionLimits(
            **{
                f.name: getattr(self, f.name) * k ** power[f.name.rsplit("_", 1)[1]]
                for f in fields(self)
            }
        )

    def to_mapping(self) -> dict[str, float]:
        """The limits as a plain dict (e.g. for YAML or run metadata)."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


def _positive_limit(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise MotionError(f"motion limit '{key}': must be a number, got {value!r}", key=key)
    v = float(value)
    if not math.isfinite(v):
        raise MotionError(f"motion limit '{key}': must be finite, got {v!r}", key=key)
    if v <= 0.0:
        raise MotionError(f"motion limit '{key}': must be > 0, got {v!r}", key=key)
    return v
