"""Planned motions with their drive torques (ROS-free; runs in the planning worker).

:func:`trajectory_torques` gives every sample's torques (the platform's pose, twist and, by
central differences of the twist, acceleration; the drive angles of the plan, so no IK), one
batch inverse dynamics for the whole motion. :func:`torque_checked` plans, attaches the torques
as the trajectory's ``efforts`` (what ``/hexa/drive_setpoints`` carries in ``effort``) and checks
them (:func:`~hexa_kinematics.dynamics.feasibility.check_torques`): an infeasible motion raises
:class:`~hexa_kinematics.motion.MotionError` naming the drive, the time, the torque and the
limit, or, with ``TorqueCheck.stretch``, is planned again slower until it fits, and its
``note`` says so. docs/dynamics.md, "Torque-feasible plans and capacity maps".
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from .dynamics.feasibility import (
    BoolArray,
    FloatArray,
    TorqueCheck,
    TorqueVerdict,
    check_motion,
    motion_accelerations,
    sample_torques,
    torque_stretch,
)
from .dynamics.model import DynamicsModel
from .motion import MotionError, Trajectory

__all__ = [
    "STRETCH_ATTEMPTS", "torque_checked", "trajectory_motion", "trajectory_torques", "with_efforts",
]  # fmt: skip

#: Plans of one goal at most when stretching for the torques (the first estimate nearly always
#: fits: the time law scales exactly; rounding to the sample grid may need one more).
STRETCH_ATTEMPTS = 4
#: The stretch estimate is taken this much slower (speed) to absorb the grid's rounding.
STRETCH_MARGIN = 0.995


def trajectory_motion(traj: Trajectory) -> tuple[FloatArray, FloatArray]:
    """``(twists, accels)`` (N, 6) of every sample of ``traj``; the last sample at rest (its
    torques hold the goal still)."""
    twists = np.hstack((traj.linear_velocities, traj.angular_velocities))
    accels = motion_accelerations(twists, traj.dt)
    twists[-1] = 0.0
    accels[-1] = 0.0
    return twists, accels


def trajectory_torques(
    model: DynamicsModel, traj: Trajectory
) -> tuple[FloatArray, FloatArray, BoolArray, TorqueVerdict]:
    """``(τ, τ_static, valid, verdict)`` of every sample of ``traj``
    (:func:`~.dynamics.feasibility.check_motion`)."""
    twists, accels = trajectory_motion(traj)
    return check_motion(model, traj.positions, traj.quaternions, twists, accels, traj.dt,
                        traj.angles)


def with_efforts(model: DynamicsModel, traj: Trajectory) -> Trajectory:
    """``traj`` with its ``efforts`` (no check: e.g. a canceled goal's stop)."""
    twists, accels = trajectory_motion(traj)
    tau, _, _ = sample_torques(model, traj.positions, traj.quaternions, twists, accels,
                               traj.angles)
    tau.setflags(write=False)
    return replace(traj, efforts=tau)


def torque_checked(check: TorqueCheck | None, plan: Callable[[float], Trajectory]) -> Trajectory:
    """``plan(f)`` (the motion with speeds x ``f``, 1: as planned), with its efforts, checked
    against the drive torque limits (module docstring). ``check`` None: ``plan(1)`` as it is."""
    traj = plan(1.0)
    if check is None:
        return traj
    model = check.model
    factor = 1.0
    first = None
    for _ in range(STRETCH_ATTEMPTS):
        tau, tau_s, valid, verdict = trajectory_torques(model, traj)
        if verdict.feasible:
            tau.setflags(write=False)
            note = "" if first is None else (
                f"slowed to {factor:.3g}x speed for the drive torques ({first.text()}; now "
                f"peak {verdict.peak:.3g} N·m, RMS {verdict.rms:.3g} N·m)"
            )
            return replace(traj, efforts=tau, note=note)
        if first is None:
            first = verdict
        if not check.stretch:
            break
        f = torque_stretch(model, tau, tau_s) if valid.all() else 0.0
        if f <= 0.0 or verdict.rule == "hold":
            break
        factor *= min(f * STRETCH_MARGIN, 0.98)
        try:
            traj = plan(factor)
        except (MotionError, ValueError) as exc:
            raise MotionError(
                f"motion rejected: {first.text()}; slowing it to {factor:.3g}x speed failed: {exc}",
                key=first.drive or None, time=first.time,
            ) from None
    assert first is not None
    how = "" if not check.stretch else (
        " (no slower time scaling fits: gravity alone breaks the limit)"
        if verdict.rule in ("hold", "singular") or torque_stretch(model, tau, tau_s) <= 0.0
        else f" (still after slowing to {factor:.3g}x speed)"
    )
    raise MotionError(f"motion rejected: {first.text()}{how}", key=first.drive or None,
                      time=first.time)
