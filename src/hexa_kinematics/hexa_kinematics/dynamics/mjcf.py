"""The mechanism as a MuJoCo model (MJCF), generated from the geometry and the inertia YAML.

URDF cannot describe a closed chain; MJCF can: each carriage is a body on a hinge about the ring
axis, each rod a body on a ball joint at its carriage, the platform (with the payload welded to
it) a free body, and each rod's far end is tied to its platform vertex by a ``connect`` equality.
The model is written at the home configuration (where MuJoCo takes the connect anchors to be
satisfied). This is the independent engine the inverse dynamics is tested against
(docs/dynamics.md); ``python -m hexa_kinematics.dynamics --mjcf FILE`` writes it.

Names: joints ``drive_a1`` ... ``drive_b3`` (hinges, radians from the home angle),
``rod_<drive>`` (balls), ``platform`` (free); sites ``tip_<drive>`` (a rod's vertex end) and
``vertex_1..3``. The rod's inertia about its own axis, zero in the model, is a tiny positive
number here (MuJoCo needs one): the rod's spin about its axis is then a degree of freedom that
carries no load and is held at zero by whoever uses the model.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hexa_runtime.joints import JOINT_NAMES

from ..inverse import inverse
from .model import DynamicsModel

__all__ = ["AXIAL_INERTIA_FRACTION", "mjcf_from_model", "rod_frames"]

#: The rod's inertia about its own axis, as a fraction of the inertia across it.
AXIAL_INERTIA_FRACTION = 1e-9


def _f(values: Sequence[float] | np.ndarray) -> str:
    return " ".join(repr(float(v)) for v in values)


def _quat_z_to(d: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of the shortest rotation taking +z to the unit vector d."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, d)
    s = float(np.linalg.norm(axis))
    c = float(d @ z)
    if s < 1e-15:
        return np.array([1.0, 0.0, 0.0, 0.0]) if c > 0 else np.array([0.0, 1.0, 0.0, 0.0])
    angle = math.atan2(s, c)
    axis /= s
    return np.concatenate(([math.cos(angle / 2)], math.sin(angle / 2) * axis))


def rod_frames(model: DynamicsModel) -> list[tuple[float, np.ndarray]]:
    """Per drive, its home angle and the rod body's quaternion (w, x, y, z) in the carriage
    frame at home (z along the rod, from the carriage joint to the vertex)."""
    g = model.geometry
    home = g.home_pose()
    q0 = inverse(g, home)
    rot = np.asarray(home.rotation_matrix())
    p = np.asarray(home.position)
    out = []
    for k, qk in enumerate(q0):
        lx, ly = g.vertices_local[k // 2]
        c_world = p + rot @ np.array([lx, ly, 0.0])
        a_world = g.ring_radius * np.array([math.cos(qk), math.sin(qk), 0.0])
        d = (c_world - a_world) / g.rod_length
        cz, sz = math.cos(qk), math.sin(qk)
        d_carriage = np.array([cz * d[0] + sz * d[1], -sz * d[0] + cz * d[1], d[2]])
        out.append((qk, _quat_z_to(d_carriage)))
    return out


def mjcf_from_model(model: DynamicsModel, *, timestep: float = 0.0005) -> str:
    """MJCF text of the mechanism at home (see the module docstring)."""
    g, ine = model.geometry, model.inertia
    R, length = g.ring_radius, g.rod_length
    rod = ine.rod
    rotor = ine.drive.reflected_inertia
    axial = max(rod.inertia * AXIAL_INERTIA_FRACTION, 1e-12)
    lines = [
        '<mujoco model="hexa">',
        '  <compiler angle="radian" inertiafromgeom="false"/>',
        f'  <option gravity="{_f(ine.gravity)}" timestep="{timestep!r}" integrator="RK4"/>',
        "  <worldbody>",
    ]
    for (qk, quat), name in zip(rod_frames(model), JOINT_NAMES, strict=True):
        # The carriage's own inertia about the ring axis is the reflected rotor (N² J_rotor);
        # equal moments about x and y keep the tensor physical and carry nothing on a hinge.
        lines += [
            f'    <body name="carriage_{name}" euler="0 0 {qk!r}">',
            f'      <joint name="{name}" type="hinge" axis="0 0 1"/>',
            f'      <inertial pos="{R!r} 0 0" mass="{ine.carriage_mass!r}" '
            f'diaginertia="{_f([rotor, rotor, rotor])}"/>',
            f'      <body name="rod_{name}" pos="{R!r} 0 0" quat="{_f(quat)}">',
            f'        <joint name="rod_{name}" type="ball"/>',
            f'        <inertial pos="0 0 {rod.com!r}" mass="{rod.mass!r}" '
            f'diaginertia="{_f([rod.inertia, rod.inertia, axial])}"/>',
            f'        <site name="tip_{name}" pos="0 0 {length!r}"/>',
            "      </body>",
            "    </body>",
        ]
    pl = ine.platform
    lines += [
        f'    <body name="platform" pos="0 0 {g.home_height!r}">',
        '      <freejoint name="platform"/>',
        f'      <inertial pos="{_f(pl.com)}" mass="{pl.mass!r}" fullinertia="{_f(pl.inertia)}"/>',
    ]
    for i, (lx, ly) in enumerate(g.vertices_local):
        lines.append(f'      <site name="vertex_{i + 1}" pos="{lx!r} {ly!r} 0"/>')
    pay = ine.payload
    if pay.mass > 0.0:
        # MuJoCo wants a body's principal moments > 0: a point payload gets a vanishing sphere.
        inertia = list(pay.inertia)
        if max(inertia[:3]) <= 0.0:
            inertia = [1e-12, 1e-12, 1e-12, 0.0, 0.0, 0.0]
        lines += [
            '      <body name="payload">',
            f'        <inertial pos="{_f(pay.com)}" mass="{pay.mass!r}" '
            f'fullinertia="{_f(inertia)}"/>',
            "      </body>",
        ]
    lines += ["    </body>", "  </worldbody>", "  <equality>"]
    for name in JOINT_NAMES:
        lines.append(
            f'    <connect name="loop_{name}" body1="rod_{name}" body2="platform" '
            f'anchor="0 0 {length!r}"/>'
        )
    lines += ["  </equality>", "</mujoco>", ""]
    return "\n".join(lines)
