"""Torque-feasible motions: the drive torques of a sampled trajectory and their check against
the drive limits (docs/dynamics.md, "Torque-feasible plans and capacity maps"). ROS-free.

The rules, per drive, with the model's payload:

- **peak**: ``|τ| <= torque_limit_peak`` at every sample;
- **continuous**: the RMS of ``τ`` over the motion's samples ``<= torque_limit_continuous``
  (what heats a motor: the thermal time constant is far longer than one motion), and holding
  the last pose still afterwards (its gravity torque) ``<= torque_limit_continuous``;
- a sample at a parallel singularity (no finite torque holds the platform) is infeasible.

:func:`check_motion` is the check (two batch inverse dynamics over every sample, the motion and
its gravity part: 10,000 samples in about 15 ms); :func:`torque_stretch` the slowest-enough time
scale when asked to stretch instead of rejecting. Under a pure time scaling by ``f`` (speeds
x f, the same path) the motion part of every torque scales by ``f²`` and the gravity part not at
all, so the largest ``f²`` that meets each rule is closed-form: linear for the peak, the root of
a quadratic for the RMS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..geometry import JOINT_NAMES, Geometry
from .model import DynamicsModel, Inertia
from .virtual_work import inverse_dynamics_batch

__all__ = [
    "TorqueCheck",
    "TorqueVerdict",
    "check_motion",
    "check_torques",
    "motion_accelerations",
    "sample_torques",
    "torque_stretch",
]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
#: Relative tolerance of the limit comparisons (round-off only).
TOLERANCE = 1e-9


@dataclass(frozen=True)
class TorqueCheck:
    """What a planner needs to check torques: the geometry, the inertia (with the payload) and
    whether an infeasible motion is slowed down (``stretch``) instead of rejected. Picklable
    (the planning worker gets it with every goal); the model is built where it is used."""

    geometry: Geometry
    inertia: Inertia
    stretch: bool = False
    _model: list[DynamicsModel] = field(default_factory=list, compare=False, repr=False)

    @classmethod
    def of(cls, model: DynamicsModel, stretch: bool = False) -> TorqueCheck:
        check = cls(model.geometry, model.inertia, stretch)
        check._model.append(model)
        return check

    @property
    def model(self) -> DynamicsModel:
        if not self._model:
            self._model.append(DynamicsModel(self.geometry, self.inertia))
        return self._model[0]

    def __getstate__(self) -> dict[str, object]:
        return {"geometry": self.geometry, "inertia": self.inertia, "stretch": self.stretch}

    def __setstate__(self, state: dict[str, object]) -> None:
        for k, v in state.items():
            object.__setattr__(self, k, v)
        object.__setattr__(self, "_model", [])


@dataclass(frozen=True)
class TorqueVerdict:
    """The outcome of :func:`check_torques`. When infeasible: ``rule`` ("peak", "continuous",
    "hold" or "singular"), the ``drive``, the sample ``index`` and its ``time`` (s from the
    start), the ``torque`` needed and the ``limit`` [N·m]. Always: ``peak`` (largest ``|τ|``),
    ``peak_drive``, ``peak_index`` and ``rms`` (largest RMS) of the motion."""

    feasible: bool
    rule: str
    drive: str
    index: int
    time: float
    torque: float
    limit: float
    peak: float
    peak_drive: str
    peak_index: int
    rms: float

    def text(self) -> str:
        """The reason, for a rejection (names the drive, the time, the torque and the limit)."""
        if self.feasible:
            return (f"drive torques within the limits (peak {self.peak:.3g} N·m on "
                    f"{self.peak_drive}, RMS {self.rms:.3g} N·m)")
        at = f"at t = {self.time:.3f} s"
        if self.rule == "singular":
            return (f"{at} the mechanism is at a parallel singularity: no finite drive torque "
                    "holds the platform")
        if self.rule == "peak":
            return (f"{self.drive} needs {self.torque:+.3f} N·m {at}, beyond its peak torque "
                    f"limit ±{self.limit:g} N·m")
        if self.rule == "hold":
            return (f"{self.drive} needs {self.torque:+.3f} N·m to hold the last pose still ({at}"
                    f"), beyond its continuous torque limit ±{self.limit:g} N·m")
        return (f"{self.drive} needs {self.torque:.3f} N·m RMS over the motion (its largest "
                f"|torque| {at}), over its continuous torque limit {self.limit:g} N·m")


def motion_accelerations(velocities: npt.ArrayLike, dt: float) -> FloatArray:
    """Accelerations (N, k) of sampled velocities (N, k) ``dt`` apart: central differences
    (one-sided at the ends); zero for a single sample."""
    v = np.asarray(velocities, dtype=np.float64)
    if v.shape[0] < 2:
        return np.zeros_like(v)
    return np.asarray(np.gradient(v, dt, axis=0))


def sample_torques(
    model: DynamicsModel,
    positions: npt.ArrayLike,
    quaternions: npt.ArrayLike,
    twists: npt.ArrayLike,
    accels: npt.ArrayLike,
    angles: npt.ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """``(τ, τ_static, valid)`` (N, 6), (N, 6), (N,) of a sampled motion: the torques, and the
    gravity part of them (the same poses at rest)."""
    tau, ok = inverse_dynamics_batch(model, positions, quaternions, twists, accels, angles=angles)
    tau_s, ok_s = inverse_dynamics_batch(model, positions, quaternions, angles=angles)
    return tau, tau_s, np.asarray(ok & ok_s)


def check_torques(
    model: DynamicsModel,
    tau: FloatArray,
    valid: BoolArray,
    dt: float,
    hold: FloatArray | None = None,
) -> TorqueVerdict:
    """Check the torques ``tau`` (N, 6) of a motion sampled ``dt`` apart (``valid`` (N,): False
    at a singular or unreachable sample) against the model's limits (module docstring).
    ``hold``: the torques (6,) that hold the last pose still afterwards (None: not checked)."""
    drive = model.inertia.drive
    peak_lim, cont_lim = drive.torque_limit_peak, drive.torque_limit_continuous
    n = tau.shape[0]
    a = np.abs(np.where(valid[:, None], tau, 0.0))
    flat = int(np.argmax(a))
    pk, pd = divmod(flat, 6)
    peak = float(a[pk, pd])
    rms_all = np.sqrt(np.mean(np.where(valid[:, None], tau, 0.0) ** 2, axis=0))
    rd = int(np.argmax(rms_all))
    rms = float(rms_all[rd])

    def verdict(ok: bool, rule: str, k: int, d: int, torque: float, limit: float) -> TorqueVerdict:
        return TorqueVerdict(ok, rule, JOINT_NAMES[d] if d >= 0 else "", k, max(k, 0) * dt,
                             torque, limit, peak, JOINT_NAMES[pd], pk, rms)

    def bad(rule: str, k: int, d: int, torque: float, limit: float) -> TorqueVerdict:
        return verdict(False, rule, k, d, torque, limit)

    if not valid.all():
        k = int(np.flatnonzero(~valid)[0])
        return bad("singular", k, 0, math.inf, peak_lim)
    if peak > peak_lim * (1.0 + TOLERANCE):
        return bad("peak", pk, pd, float(tau[pk, pd]), peak_lim)
    if rms_all[rd] > cont_lim * (1.0 + TOLERANCE):
        k = int(np.argmax(a[:, rd]))
        return bad("continuous", k, rd, float(rms_all[rd]), cont_lim)
    if hold is not None:
        h = np.abs(np.asarray(hold, dtype=np.float64))
        hd = int(np.argmax(h)) if np.isfinite(h).all() else int(np.argmax(~np.isfinite(h)))
        if not h[hd] <= cont_lim * (1.0 + TOLERANCE):
            return bad("hold", n - 1, hd, float(np.asarray(hold)[hd]), cont_lim)
    return verdict(True, "", -1, -1, 0.0, 0.0)


def check_motion(
    model: DynamicsModel,
    positions: npt.ArrayLike,
    quaternions: npt.ArrayLike,
    twists: npt.ArrayLike,
    accels: npt.ArrayLike,
    dt: float,
    angles: npt.ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray, BoolArray, TorqueVerdict]:
    """The torques of a sampled motion and their check, holding the last pose afterwards:
    ``(τ, τ_static, valid, verdict)`` (:func:`sample_torques`, :func:`check_torques`)."""
    tau, tau_s, valid = sample_torques(model, positions, quaternions, twists, accels, angles)
    hold = tau_s[-1] if tau_s.shape[0] else None
    return tau, tau_s, valid, check_torques(model, tau, valid, dt, hold=hold)


def torque_stretch(model: DynamicsModel, tau: FloatArray, tau_static: FloatArray) -> float:
    """The largest time scale ``f`` in (0, 1] (speeds x f) at which the same path meets the
    peak and continuous limits, from the torques ``tau`` of the motion at ``f = 1`` and their
    gravity part ``tau_static`` (module docstring); 0 when no slowing helps (gravity alone
    breaks a limit), 1 when it already fits."""
    drive = model.inertia.drive
    peak_lim, cont_lim = drive.torque_limit_peak, drive.torque_limit_continuous
    s, d = tau_static, tau - tau_static
    if not (np.isfinite(s).all() and np.isfinite(d).all()):
        return 0.0
    if np.abs(s).max(initial=0.0) > peak_lim or np.sqrt(np.mean(s * s, axis=0)).max() > cont_lim:
        return 0.0
    g = 1.0
    ad = np.abs(d)
    moving = ad > 0.0
    if moving.any():  # |s + g d| <= P  <=>  g <= (P - sign(d) s) / |d|
        room = (peak_lim - np.sign(d) * s)[moving] / ad[moving]
        g = min(g, float(room.min()))
    # mean((s + g d)²) <= C²:  A g² + B g + c <= 0, c <= 0 (checked above): the larger root
    A = np.mean(d * d, axis=0)
    B = 2.0 * np.mean(s * d, axis=0)
    c = np.mean(s * s, axis=0) - cont_lim * cont_lim
    for a_, b_, c_ in zip(A.tolist(), B.tolist(), c.tolist(), strict=True):
        if a_ > 0.0:
            g = min(g, (-b_ + math.sqrt(max(b_ * b_ - 4.0 * a_ * c_, 0.0))) / (2.0 * a_))
    return math.sqrt(max(g, 0.0))
