"""A planned motion: the sampled, fully checked trajectory."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..pose import Pose
from .limits import FloatArray


# ----------------------------------------------------------------------------------- trajectory
@dataclass(frozen=True)
class Trajectory:
    """A sampled, fully checked motion (arrays are read-only).

    ``dt`` (s); ``times`` (N,) = ``k dt``; ``positions`` (N, 3) m; ``quaternions`` (N, 4) xyzw,
    sign-continuous; ``angles`` (N, 6) rad, continuous (first row unwrapped next to the start
    angles); ``velocities`` (N, 6) drive rates rad/s; ``linear_velocities`` and
    ``angular_velocities`` (N, 3) the platform twist (base frame); ``duration`` = ``times[-1]``;
    ``arrival_indices`` the sample index at which each waypoint is reached (one entry for a
    single goal). The first sample is the start, the last is exactly the goal. ``efforts``
    (N, 6) N·m: the drive torques of every sample when the plan computed them (None: not), the
    last row the torques that hold the goal still; ``note``: what the planner did beyond the
    limits' plan (e.g. slowed down for the drive torques), "" if nothing.
    """

    dt: float
    times: FloatArray
    positions: FloatArray
    quaternions: FloatArray
    angles: FloatArray
    velocities: FloatArray
    linear_velocities: FloatArray
    angular_velocities: FloatArray
    arrival_indices: tuple[int, ...]
    efforts: FloatArray | None = None
    note: str = ""

    @property
    def duration(self) -> float:
        """Time of the last sample (s); 0 for a 1-sample trajectory."""
        return float(self.times[-1])

    def __len__(self) -> int:
        return int(self.times.shape[0])

    def index_at(self, t: float) -> int:
        """Index of the sample nearest ``t`` (s from the start), clamped to the trajectory."""
        if not math.isfinite(t):
            raise ValueError(f"t must be finite, got {t!r}")
        return int(min(max(round(t / self.dt), 0), len(self) - 1))

    def pose(self, k: int) -> Pose:
        """The platform pose of sample ``k``."""
        return Pose(tuple(self.positions[k]), tuple(self.quaternions[k]))

    def state_at(
        self, t: float
    ) -> tuple[Pose, tuple[tuple[float, float, float], tuple[float, float, float]]]:
        """``(pose, (v, omega))`` of the sample nearest ``t``: the start state of a preemption.

        Pass the twist as ``start_twist`` and ``angles[index_at(t)]`` as ``start_angles``.
        """
        k = self.index_at(t)
        v = self.linear_velocities[k]
        w = self.angular_velocities[k]
        return self.pose(k), (
            (float(v[0]), float(v[1]), float(v[2])),
            (float(w[0]), float(w[1]), float(w[2])),
        )
