"""The inertial description of the mechanism (``config/inertia.yaml``) and the model built from it.

:class:`Inertia` is what the YAML file says, validated: gravity, the drives (gear, Kt, rotor,
torque limits), one carriage, one rod, the platform and an optional :class:`Payload`.
:class:`DynamicsModel` joins an :class:`Inertia` with a :class:`~hexa_kinematics.Geometry` and
holds the constants the algorithms in :mod:`.inverse_dynamics` read (Pinocchio's model/data split:
the model is immutable; a payload change makes a new model with :meth:`DynamicsModel.with_payload`).

Conventions: SI units; inertia tensors are ``(ixx, iyy, izz, ixy, ixz, iyz)`` about the body's
centre of mass in the body's frame (``hexa_platform`` for the platform and the payload); torques
are about the ring axis at the drive side. Derivations: docs/dynamics.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ..errors import InertiaError
from ..geometry import Geometry, config_path

__all__ = [
    "Body",
    "DriveParams",
    "DynamicsModel",
    "Inertia",
    "Payload",
    "RodParams",
    "default_inertia_path",
]

Tensor6 = tuple[float, float, float, float, float, float]
Vector3 = tuple[float, float, float]


def _number(key: str, value: Any, source: str | None, *, minimum: float = 0.0,
            strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InertiaError(key, f"must be a number, got {value!r}", source)
    v = float(value)
    ok = math.isfinite(v) and (v > minimum if strict else v >= minimum)
    if not ok:
        rel = ">" if strict else ">="
        raise InertiaError(key, f"must be finite and {rel} {minimum:g}, got {v!r}", source)
    return v


def _vector(key: str, value: Any, source: str | None) -> Vector3:
    try:
        x, y, z = (float(v) for v in value)
    except (TypeError, ValueError):
        raise InertiaError(key, f"must be three numbers [x, y, z], got {value!r}", source) from None
    if not all(math.isfinite(v) for v in (x, y, z)) or any(isinstance(v, bool) for v in value):
        raise InertiaError(key, f"must be three finite numbers, got {value!r}", source)
    return (x, y, z)


def _tensor(key: str, value: Any, source: str | None) -> Tensor6:
    try:
        t = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise InertiaError(
            key, f"must be six numbers [ixx, iyy, izz, ixy, ixz, iyz], got {value!r}", source
        ) from None
    if len(t) != 6 or not all(math.isfinite(v) for v in t):
        raise InertiaError(key, f"must be six finite numbers [ixx, iyy, izz, ixy, ixz, iyz], "
                           f"got {value!r}", source)
    ixx, iyy, izz, ixy, ixz, iyz = t
    # A physical inertia tensor: principal moments >= 0 that obey the triangle inequality.
    import numpy as np

    p = np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
    tol = 1e-12 * max(max(abs(v) for v in t), 1e-300)
    if p[0] < -tol or p[0] + p[1] < p[2] - tol:
        raise InertiaError(
            key,
            f"is not a physical inertia tensor (principal moments {p.tolist()} must be >= 0 "
            f"and each at most the sum of the other two): {list(t)}",
            source,
        )
    return (ixx, iyy, izz, ixy, ixz, iyz)


def _section(data: Any, name: str, keys: Sequence[str], source: str | None,
             optional: Sequence[str] = ()) -> Mapping[str, Any]:
    if not isinstance(data, Mapping):
        raise InertiaError(name, f"must be a mapping with keys {list(keys)}, got "
                           f"{type(data).__name__}", source)
    prefix = "" if name == "<root>" else f"{name}."
    unknown = sorted(set(data) - set(keys))
    if unknown:
        raise InertiaError(f"{prefix}{unknown[0]}", f"unknown key; allowed: {list(keys)}", source)
    for k in keys:
        if k not in data and k not in optional:
            raise InertiaError(f"{prefix}{k}", "missing", source)
    return data


@dataclass(frozen=True)
class Body:
    """A rigid body: mass [kg], centre of mass [m] and inertia tensor about it [kg·m²], in the
    body's frame."""

    mass: float
    com: Vector3 = (0.0, 0.0, 0.0)
    inertia: Tensor6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    @classmethod
    def from_mapping(cls, data: Any, name: str, source: str | None = None) -> Body:
        d = _section(data, name, ("mass", "com", "inertia"), source)
        return cls(
            mass=_number(f"{name}.mass", d["mass"], source),
            com=_vector(f"{name}.com", d["com"], source),
            inertia=_tensor(f"{name}.inertia", d["inertia"], source),
        )

    def to_mapping(self) -> dict[str, Any]:
        return {"mass": self.mass, "com": list(self.com), "inertia": list(self.inertia)}


class Payload(Body):
    """A part fixed to the platform (frame ``hexa_platform``); ``Payload(0.0)`` is none."""

    @classmethod
    def point(cls, mass: float, com: Sequence[float] = (0.0, 0.0, 0.0)) -> Payload:
        """A point-mass payload of ``mass`` kg at ``com`` (m, hexa_platform), checked."""
        return cls(
            mass=_number("payload.mass", mass, None),
            com=_vector("payload.com", com, None),
        )


@dataclass(frozen=True)
class DriveParams:
    """One drive: gear ratio N, torque constant Kt [N·m/A] (motor side), rotor inertia [kg·m²]
    (motor side) and the torque limits at the drive side [N·m]."""

    gear_ratio: float = 20.0
    torque_constant: float = 0.05
    rotor_inertia: float = 1.2e-5
    torque_limit_continuous: float = 4.0
    torque_limit_peak: float = 10.0

    @property
    def reflected_inertia(self) -> float:
        """``N² J_rotor`` [kg·m²]: the rotor's inertia as the drive shaft feels it."""
        return self.gear_ratio * self.gear_ratio * self.rotor_inertia


@dataclass(frozen=True)
class RodParams:
    """One rod: mass [kg], centre of mass [m from the carriage joint along the rod] and inertia
    about it across the rod [kg·m²] (about its own axis: zero)."""

    mass: float = 0.04
    com: float = 0.175
    inertia: float = 4.083e-4


_TOP = ("gravity", "drive", "carriage", "rod", "platform", "payload")
_DRIVE = ("gear_ratio", "torque_constant", "rotor_inertia", "torque_limit_continuous",
          "torque_limit_peak")


@dataclass(frozen=True)
class Inertia:
    """The validated content of ``config/inertia.yaml`` (see that file for the meaning of each
    key). Build with :meth:`from_yaml`, :meth:`from_mapping` or :meth:`default`."""

    gravity: Vector3 = (0.0, 0.0, -9.81)
    drive: DriveParams = field(default_factory=DriveParams)
    carriage_mass: float = 0.35
    rod: RodParams = field(default_factory=RodParams)
    platform: Body = field(
        default_factory=lambda: Body(0.5, (0.0, 0.0, 0.004), (8.4e-4, 8.4e-4, 1.667e-3, 0, 0, 0))
    )
    payload: Payload = field(default_factory=lambda: Payload(0.0))
    source: str | None = field(default=None, compare=False, repr=False)

    @classmethod
    def default(cls) -> Inertia:
        """The installed ``config/inertia.yaml`` (the table-top default)."""
        return cls.from_yaml(default_inertia_path())

    @classmethod
    def from_mapping(cls, data: Any, source: str | None = None) -> Inertia:
        top = _section(data, "<root>", _TOP, source)
        s = source
        dr = _section(top["drive"], "drive", _DRIVE, s)
        drive = DriveParams(
            gear_ratio=_number("drive.gear_ratio", dr["gear_ratio"], s, strict=True),
            torque_constant=_number("drive.torque_constant", dr["torque_constant"], s, strict=True),
            rotor_inertia=_number("drive.rotor_inertia", dr["rotor_inertia"], s),
            torque_limit_continuous=_number(
                "drive.torque_limit_continuous", dr["torque_limit_continuous"], s, strict=True),
            torque_limit_peak=_number("drive.torque_limit_peak", dr["torque_limit_peak"], s,
                                      strict=True),
        )
        if drive.torque_limit_peak < drive.torque_limit_continuous:
            raise InertiaError("drive.torque_limit_peak",
                               "must be >= drive.torque_limit_continuous", s)
        car = _section(top["carriage"], "carriage", ("mass",), s)
        rd = _section(top["rod"], "rod", ("mass", "com", "inertia"), s)
        rod = RodParams(
            mass=_number("rod.mass", rd["mass"], s),
            com=_number("rod.com", rd["com"], s),
            inertia=_number("rod.inertia", rd["inertia"], s),
        )
        platform = Body.from_mapping(top["platform"], "platform", s)
        if platform.mass <= 0.0:
            raise InertiaError("platform.mass", "must be > 0 kg", s)
        payload = Body.from_mapping(top["payload"], "payload", s)
        return cls(
            gravity=_vector("gravity", top["gravity"], s),
            drive=drive,
            carriage_mass=_number("carriage.mass", car["mass"], s),
            rod=rod,
            platform=platform,
            payload=Payload(payload.mass, payload.com, payload.inertia),
            source=source,
        )

    @classmethod
    def from_yaml(cls, path: str | Path) -> Inertia:
        """Load an ``inertia.yaml``; errors name the file, the key and the rule."""
        from hexa_runtime.yaml_config import read_yaml

        def err(msg: str) -> InertiaError:
            return InertiaError("<file>", msg)

        data = read_yaml(path, err)  # type: ignore[arg-type]
        if data is None:
            raise InertiaError("<root>", "file is empty", str(path))
        return cls.from_mapping(data, source=str(path))

    def with_payload(self, payload: Payload) -> Inertia:
        return replace(self, payload=payload)

    def to_mapping(self) -> dict[str, Any]:
        """The YAML form (what :meth:`from_mapping` reads back)."""
        d = self.drive
        return {
            "gravity": list(self.gravity),
            "drive": {k: getattr(d, k) for k in _DRIVE},
            "carriage": {"mass": self.carriage_mass},
            "rod": {"mass": self.rod.mass, "com": self.rod.com, "inertia": self.rod.inertia},
            "platform": self.platform.to_mapping(),
            "payload": self.payload.to_mapping(),
        }


def default_inertia_path() -> Path:
    """Path of the installed ``config/inertia.yaml`` (share/ when installed, else the source)."""
    return config_path("inertia.yaml")


@dataclass(frozen=True)
class DynamicsModel:
    """Geometry + inertia, with the derived constants the algorithms read.

    Derived (``__post_init__``): the platform and payload as one rigid body (``mass``, ``com``
    in hexa_platform, ``inertia_com`` about that centre, row-major 3x3); the rod's constant
    endpoint mass matrix ``(m_aa, m_ac, m_cc)`` and its gravity shares ``(w_a, w_c)``; the drive
    inertia ``drive_inertia = m_c R² + N² J_rotor`` about the ring axis.
    """

    geometry: Geometry
    inertia: Inertia
    mass: float = field(init=False, compare=False)
    com: Vector3 = field(init=False, compare=False)
    inertia_com: tuple[Vector3, Vector3, Vector3] = field(init=False, compare=False)
    rod_mass_matrix: Vector3 = field(init=False, compare=False)
    rod_gravity_share: tuple[float, float] = field(init=False, compare=False)
    drive_inertia: float = field(init=False, compare=False)

    def __post_init__(self) -> None:
        g, ine = self.geometry, self.inertia
        rod = ine.rod
        length = g.rod_length
        if rod.com > length:
            raise InertiaError("rod.com", f"must be within the rod, 0..{length:g} m, got "
                               f"{rod.com:g}", ine.source)
        bodies = [ine.platform] + ([ine.payload] if ine.payload.mass > 0.0 else [])
        m = sum(b.mass for b in bodies)
        c = tuple(sum(b.mass * b.com[i] for b in bodies) / m for i in range(3))
        tensor = [[0.0] * 3 for _ in range(3)]
        for b in bodies:
            ixx, iyy, izz, ixy, ixz, iyz = b.inertia
            own = ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))
            r = [b.com[i] - c[i] for i in range(3)]
            r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
            for i in range(3):
                for j in range(3):  # parallel-axis theorem to the joint centre of mass
                    tensor[i][j] += own[i][j] + b.mass * ((r2 if i == j else 0.0) - r[i] * r[j])
        # Line mass from the carriage joint (s = 0) to the vertex joint (s = 1): moments
        # M0 = m, M1 = m s_c, M2 = I_t / l² + m s_c²; T = ½ [vA vC] [[M0-2M1+M2, M1-M2],
        # [M1-M2, M2]] [vA vC]^T (docs/dynamics.md).
        sc = rod.com / length
        m0, m1 = rod.mass, rod.mass * sc
        m2 = rod.inertia / (length * length) + rod.mass * sc * sc
        object.__setattr__(self, "mass", m)
        object.__setattr__(self, "com", (c[0], c[1], c[2]))
        object.__setattr__(self, "inertia_com", tuple(tuple(row) for row in tensor))
        object.__setattr__(self, "rod_mass_matrix", (m0 - 2.0 * m1 + m2, m1 - m2, m2))
        object.__setattr__(self, "rod_gravity_share", (m0 - m1, m1))
        object.__setattr__(
            self, "drive_inertia",
            ine.carriage_mass * g.ring_radius * g.ring_radius + ine.drive.reflected_inertia,
        )

    @classmethod
    def default(cls) -> DynamicsModel:
        return cls(Geometry.default(), Inertia.default())

    def with_payload(self, payload: Payload) -> DynamicsModel:
        """This model with ``payload`` on the platform (the geometry is shared)."""
        return DynamicsModel(self.geometry, self.inertia.with_payload(payload))

    def c_fields(self, singular_pivot: float) -> dict[str, tuple[float, ...]]:
        """The fields of ``hexa_dyn_model_t`` (hexa_dynamics.h), in its order: what the compiled
        path and the simulated target's C plant read."""
        g = self.geometry
        return {
            "ring_radius": (g.ring_radius,),
            "rod_length": (g.rod_length,),
            "vertices": tuple(v for xy in g.vertices_local for v in xy),
            "gravity": tuple(self.inertia.gravity),
            "mass": (self.mass,),
            "com": tuple(self.com),
            "inertia": tuple(v for row in self.inertia_com for v in row),
            "rod_mass": tuple(self.rod_mass_matrix),
            "rod_weight": tuple(self.rod_gravity_share),
            "drive_inertia": (self.drive_inertia,),
            "carriage_mass": (self.inertia.carriage_mass,),
            "singular_pivot": (singular_pivot,),
        }
