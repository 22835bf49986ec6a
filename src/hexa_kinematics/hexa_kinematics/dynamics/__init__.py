"""Dynamics of the mechanism: the inertial model and the inverse dynamics of the closed chain.

::

    model = DynamicsModel(Geometry.default(), Inertia.default())   # or DynamicsModel.default()
    inverse_dynamics(model, pose, twist, accel) -> six drive torques [N·m]
    inverse_dynamics_batch(model, positions, quaternions, twists, accels) -> (torques, valid)
    gravity_torques(model, pose); drive_motion(model, pose, twist, accel) -> (q, q', q'')
    model.with_payload(Payload.point(3.0, (0, 0, 0.05)))

Derivation and validation (against MuJoCo): docs/dynamics.md.
"""

from .model import (
    Body,
    DriveParams,
    DynamicsModel,
    Inertia,
    Payload,
    RodParams,
    default_inertia_path,
)
from .virtual_work import (
    drive_motion,
    gravity_torques,
    inverse_dynamics,
    inverse_dynamics_batch,
    inverse_dynamics_py,
    platform_motion,
)

__all__ = [
    "Body",
    "DriveParams",
    "DynamicsModel",
    "Inertia",
    "Payload",
    "RodParams",
    "default_inertia_path",
    "drive_motion",
    "gravity_torques",
    "inverse_dynamics",
    "inverse_dynamics_batch",
    "inverse_dynamics_py",
    "platform_motion",
]
