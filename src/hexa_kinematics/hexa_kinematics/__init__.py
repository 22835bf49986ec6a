"""hexa_kinematics: kinematics of the ring-driven 6-DOF parallel mechanism (ROS-free core).

Public API (stable names)::

    Geometry.default(), Geometry.from_yaml(path)
    Pose(position, quaternion), Pose.from_rpy(x, y, z, roll, pitch, yaw), Pose.rpy()
    inverse(geometry, pose, reference=None) -> 6 drive angles (rad)
    inverse_batch(geometry, positions, quaternions) -> (angles (N, 6), valid (N,))
    forward(geometry, angles, seed=None) -> Pose
    forward_all(geometry, angles) -> list[Pose]
    jacobian(geometry, pose), condition_number(geometry, pose)
    UnreachableError (a ValueError), GeometryError, KinematicsError

Units: metres and radians; frames ``hexa_base`` and ``hexa_platform`` (see geometry.py).
"""

from .errors import GeometryError, KinematicsError, UnreachableError
from .forward import forward, forward_all, pose_from_vertices
from .geometry import CYCLIC_ORDER, JOINT_NAMES, Geometry, default_geometry_path
from .inverse import check_angles, inverse, inverse_batch
from .jacobian import condition_number, condition_number_batch, jacobian
from .pose import (
    Pose,
    matrix_from_quaternion,
    quaternion_from_matrix,
    quaternion_from_rpy,
    rpy_from_matrix,
)

__version__ = "0.1.0"

__all__ = [
    "CYCLIC_ORDER",
    "JOINT_NAMES",
    "Geometry",
    "GeometryError",
    "KinematicsError",
    "Pose",
    "UnreachableError",
    "__version__",
    "check_angles",
    "condition_number",
    "condition_number_batch",
    "default_geometry_path",
    "forward",
    "forward_all",
    "inverse",
    "inverse_batch",
    "jacobian",
    "matrix_from_quaternion",
    "pose_from_vertices",
    "quaternion_from_matrix",
    "quaternion_from_rpy",
    "rpy_from_matrix",
]
