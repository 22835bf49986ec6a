"""The exception tree of hexa_kinematics.

Everything this package raises on bad input derives from :class:`KinematicsError`, which is a
:class:`ValueError`, so ``except ValueError`` keeps working for callers that do not care which rule
failed.
"""

from __future__ import annotations


class KinematicsError(ValueError):
    """Base class of every error raised by hexa_kinematics."""


class ConfigKeyError(KinematicsError):
    """A configuration (YAML file or constructor arguments) breaks a rule.

    ``key`` names the offending field (e.g. ``"rod_length"``), ``rule`` says what is allowed,
    ``source`` is the file (or None).
    """

    what = "configuration"

    def __init__(self, key: str, rule: str, source: str | None = None) -> None:
        self.key = key
        self.rule = rule
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{self.what} key '{key}': {rule}")


class GeometryError(ConfigKeyError):
    """A geometry (``config/geometry.yaml`` or constructor arguments) breaks a rule."""

    what = "geometry"


class UnreachableError(KinematicsError):
    """A pose (or a set of drive angles) violates a constraint of the mechanism.

    Attributes
    ----------
    constraint:
        One of ``"height"``, ``"circle intersection"``, ``"carriage gap"``, ``"carriage order"``,
        ``"drive limits"``, ``"joint cone"``, ``"rod reach"`` (forward kinematics: a carriage pair
        further apart than two rods), ``"assembly"`` (forward kinematics: no assembly mode found).
    vertex:
        1..3, the platform vertex ``C1..C3`` concerned, or ``None``.
    drive:
        Joint name (``"drive_a1"`` ...) concerned, or ``None``.
    """

    def __init__(
        self,
        constraint: str,
        detail: str,
        *,
        vertex: int | None = None,
        drive: str | None = None,
    ) -> None:
        self.constraint = constraint
        self.vertex = vertex
        self.drive = drive
        self.detail = detail
        prefix = f"vertex C{vertex}: " if vertex is not None else ""
        super().__init__(f"{prefix}{constraint}: {detail}")



class InertiaError(ConfigKeyError):
    """An inertial description (``config/inertia.yaml``, a payload, arguments) breaks a rule."""

    what = "inertia"
