"""Payload capacity per pose: the largest point payload the drives can carry, and the worst drive
torque (docs/dynamics.md, "Torque-feasible plans and capacity maps"). ROS-free, batch.

For a point payload of mass ``m`` at a fixed centre of mass ``c`` (``hexa_platform``) the
inverse dynamics is affine in ``m``: ``τ = τ0 + m τ1`` with ``τ0`` the torques without a
payload and ``τ1`` those of 1 kg at ``c`` less ``τ0`` (the equations of motion are linear in the
inertial parameters). Per drive, ``|τ0 + m τ1| <= L`` holds for ``m <= (L - sign(τ1) τ0) / |τ1|``;
the capacity is the smallest of the six (0 where ``|τ0| > L`` already, inf where the payload
loads no drive). Two batch evaluations per pose: 1,000,000 poses in about 1.5 s.

Limits: holding still (no ``twists``/``accels``) uses the continuous limit (what a drive may
hold indefinitely); a motion point uses the peak limit (unless ``limit`` says otherwise).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..inverse import inverse_batch
from .model import DynamicsModel, Payload
from .virtual_work import inverse_dynamics_batch

__all__ = ["Capacity", "HoldReport", "hold_report", "payload_capacity"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class Capacity:
    """Per pose (N,): ``max_payload`` [kg] (NaN where the pose is unreachable or singular),
    the drive that limits it (``limiting_drive``, index in JOINT_NAMES, -1 if none), and with
    the payload of ``mass`` kg asked about: ``worst_torque`` (largest ``|τ|``, N·m) and
    ``worst_drive``; ``limit`` the torque limit used [N·m]; ``valid`` the poses evaluated."""

    max_payload: FloatArray
    limiting_drive: IntArray
    worst_torque: FloatArray
    worst_drive: IntArray
    limit: float
    valid: BoolArray


def payload_capacity(
    model: DynamicsModel,
    positions: npt.ArrayLike,
    quaternions: npt.ArrayLike,
    com: Sequence[float] = (0.0, 0.0, 0.0),
    *,
    mass: float = 0.0,
    twists: npt.ArrayLike | None = None,
    accels: npt.ArrayLike | None = None,
    limit: float | None = None,
    angles: npt.ArrayLike | None = None,
) -> Capacity:
    """The capacity of every pose (module docstring) for a point payload at ``com``; the
    model's own payload is replaced. ``mass``: the payload whose worst torque is reported."""
    base = model.with_payload(Payload(0.0))
    unit = model.with_payload(Payload.point(1.0, com))
    Qn = np.asarray(quaternions, dtype=np.float64)
    P = np.asarray(positions, dtype=np.float64)
    if angles is None:
        angles, ok = inverse_batch(model.geometry, P, Qn.copy())
    drive = model.inertia.drive
    if limit is None:
        moving = twists is not None or accels is not None
        limit = drive.torque_limit_peak if moving else drive.torque_limit_continuous
    tau0, ok0 = inverse_dynamics_batch(base, P, Qn, twists, accels, angles=angles)
    tau_u, ok1 = inverse_dynamics_batch(unit, P, Qn, twists, accels, angles=angles)
    valid = np.asarray(ok0 & ok1)
    tau1 = tau_u - tau0
    a1 = np.abs(tau1)
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(a1 > 0.0, (limit - np.sign(tau1) * tau0) / a1, np.inf)
    room = np.where(np.abs(tau0) > limit, 0.0, room)
    k = np.argmin(room, axis=1)
    cap = np.take_along_axis(room, k[:, None], axis=1)[:, 0]
    cap = np.where(valid, np.maximum(cap, 0.0), np.nan)
    k = np.where(valid & np.isfinite(cap), k, -1)
    tau = np.abs(tau0 + float(mass) * tau1)
    w = np.argmax(np.where(valid[:, None], tau, -1.0), axis=1)
    worst = np.where(valid, np.take_along_axis(tau, w[:, None], axis=1)[:, 0], np.nan)
    return Capacity(cap, k, worst, np.where(valid, w, -1), float(limit), valid)


@dataclass(frozen=True)
class HoldReport:
    """Whether a point payload can be held still at every one of some poses (the answer of
    ``/hexa/check_payload`` without a path): ``message`` says why not, or sums up."""

    feasible: bool
    message: str
    max_payload: float  #: kg, the smallest capacity over the poses (NaN: one is unreachable)
    worst_drive: str
    worst_torque: float  #: N·m, the largest |τ| holding ``mass`` over the poses


def hold_report(
    model: DynamicsModel,
    positions: npt.ArrayLike,
    quaternions: npt.ArrayLike,
    mass: float,
    com: Sequence[float],
) -> HoldReport:
    """Can ``mass`` kg at ``com`` be held still at every pose (continuous limit)?"""
    from ..geometry import JOINT_NAMES

    Payload.point(mass, com)  # InertiaError for a bad mass or centre of mass
    c = payload_capacity(model, positions, quaternions, com, mass=mass)
    if c.valid.size == 0:
        raise ValueError("no poses given")
    if not c.valid.all():
        i = int(np.flatnonzero(~c.valid)[0])
        return HoldReport(False, f"pose {i} is unreachable or singular", float("nan"), "",
                          float("nan"))
    i = int(np.argmax(c.worst_torque))
    drive, torque = JOINT_NAMES[int(c.worst_drive[i])], float(c.worst_torque[i])
    j = int(np.argmin(c.max_payload))
    cap = float(c.max_payload[j])
    if mass > cap:
        k = int(c.limiting_drive[j])
        text = (f"pose {j}: {JOINT_NAMES[k] if k >= 0 else 'a drive'} cannot hold {mass:g} kg "
                f"still (largest here {cap:.3f} kg at this centre of mass; continuous torque "
                f"limit {c.limit:g} N·m)")
        return HoldReport(False, text, cap, drive, torque)
    text = (f"{mass:g} kg can be held at all {c.valid.size} poses: worst {torque:.3f} N·m on "
            f"{drive} (pose {i}), continuous limit {c.limit:g} N·m; capacity {cap:.3f} kg")
    return HoldReport(True, text, cap, drive, torque)
