"""Geometry of the ring-driven 6-DOF parallel mechanism.

Conventions (docs/mechanism.md, REP-103): metres and radians. ``hexa_base`` has its origin at the
ring centre, z up; the six carriages move on the ring of radius ``R`` in the plane ``z = 0``.
``hexa_platform`` has its origin at the centroid of the triangle ``C1 C2 C3`` (side ``a``), z along
the platform normal, ``C1`` on its +y axis and ``C2``, ``C3`` at azimuths 210 and 330 degrees.
Drive order everywhere: ``A1, B1, A2, B2, A3, B3`` (:data:`JOINT_NAMES`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hexa_runtime.joints import CYCLIC_ORDER, JOINT_NAMES

from .errors import GeometryError
from .inverse import inverse
from .pose import Pose

__all__ = ["CYCLIC_ORDER", "JOINT_NAMES", "VERTEX_AZIMUTHS", "Geometry", "default_geometry_path"]

#: Azimuths of the platform vertices C1, C2, C3 in the platform frame (rad).
VERTEX_AZIMUTHS: tuple[float, float, float] = (
    math.radians(90.0),
    math.radians(210.0),
    math.radians(330.0),
)


_KEYS = {
    "ring_radius": "R, m: radius of the carriage ring",
    "rod_length": "l, m: length of every rod between joint centres",
    "platform_side": "a, m: side of the platform triangle",
    "min_carriage_gap_deg": "degrees: smallest angle between neighbouring carriages",
    "joint_cone_limit_deg": "degrees or null: largest angle between a rod and its joint axis",
    "drive_limits_deg": "null or six [min, max] pairs in degrees (absolute, unwrapped)",
}
_REQUIRED = ("ring_radius", "rod_length", "platform_side")


def _positive_length(key: str, value: Any, source: str | None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise GeometryError(key, f"must be a number in metres, got {value!r}", source)
    v = float(value)
    if not math.isfinite(v) or v <= 0.0:
        raise GeometryError(key, f"must be a finite length > 0 m, got {v!r}", source)
    return v


@dataclass(frozen=True)
class Geometry:
    """Validated geometry of the mechanism (SI units: metres, radians).

    Parameters
    ----------
    ring_radius:
        ``R``, radius of the ring the carriages run on.
    rod_length:
        ``l``, length of each of the six rods.
    platform_side:
        ``a``, side of the equilateral platform triangle.
    min_carriage_gap:
        Smallest allowed angle between neighbouring carriages (rad). Carriages cannot pass each
        other, so their cyclic order (:data:`CYCLIC_ORDER`) never changes.
    joint_cone_limit:
        Largest allowed angle (rad) between a rod and the axis of either spherical joint (the
        vertical at a carriage, the downward platform normal at a vertex); ``None`` for no limit.
    drive_limits:
        ``None`` or six ``(min, max)`` pairs (rad) of absolute, unwrapped drive travel.
    """

    ring_radius: float = 0.25
    rod_length: float = 0.35
    platform_side: float = 0.20
    min_carriage_gap: float = math.radians(15.0)
    joint_cone_limit: float | None = math.radians(80.0)
    drive_limits: tuple[tuple[float, float], ...] | None = None
    source: str | None = field(default=None, compare=False, repr=False)

    # Derived quantities, filled in by __post_init__.
    platform_radius: float = field(init=False, compare=False, repr=False)
    home_height: float = field(init=False, compare=False, repr=False)
    home_angles: tuple[float, ...] = field(init=False, compare=False, repr=False)
    vertices_local: tuple[tuple[float, float], ...] = field(init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        src = self.source
        R = _positive_length("ring_radius", self.ring_radius, src)
        rod = _positive_length("rod_length", self.rod_length, src)
        a = _positive_length("platform_side", self.platform_side, src)
        gap = self.min_carriage_gap
        if isinstance(gap, bool) or not isinstance(gap, (int, float)) or not math.isfinite(gap):
            raise GeometryError("min_carriage_gap", f"must be a finite angle, got {gap!r}", src)
        if not 0.0 <= gap < math.radians(60.0):
            raise GeometryError(
                "min_carriage_gap",
                f"must be in [0, 60) degrees (home spaces carriages 60 degrees apart), "
                f"got {math.degrees(gap):.3f} degrees",
                src,
            )
        cone = self.joint_cone_limit
        if cone is not None:
            if isinstance(cone, bool) or not isinstance(cone, (int, float)):
                raise GeometryError(
                    "joint_cone_limit", f"must be an angle or null, got {cone!r}", src
                )
            if not (math.isfinite(cone) and 0.0 < cone <= math.pi):
                raise GeometryError(
                    "joint_cone_limit", f"must be in (0, 180] degrees, got {cone!r} rad", src
                )
        limits = self.drive_limits
        if limits is not None:
            try:
                pairs = tuple((float(lo), float(hi)) for lo, hi in limits)
            except (TypeError, ValueError):
                raise GeometryError(
                    "drive_limits", "must be null or six [min, max] pairs", src
                ) from None
            if len(pairs) != 6:
                raise GeometryError(
                    "drive_limits", f"needs six [min, max] pairs, got {len(pairs)}", src
                )
            for name, (lo, hi) in zip(JOINT_NAMES, pairs, strict=True):
                if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                    raise GeometryError(
                        "drive_limits", f"{name}: need finite min < max, got [{lo}, {hi}]", src
                    )
            object.__setattr__(self, "drive_limits", pairs)
        for key, value in (("ring_radius", R), ("rod_length", rod), ("platform_side", a)):
            object.__setattr__(self, key, value)
        object.__setattr__(self, "min_carriage_gap", float(gap))

        rp = a / math.sqrt(3.0)
        h2 = rod * rod - R * R - rp * rp
        if h2 <= 0.0:
            raise GeometryError(
                "rod_length",
                f"no reachable home: need l^2 > R^2 + a^2/3 (l={rod} m, R={R} m, a={a} m)",
                src,
            )
        object.__setattr__(self, "platform_radius", rp)
        object.__setattr__(self, "home_height", math.sqrt(h2))
        object.__setattr__(
            self,
            "vertices_local",
            tuple((rp * math.cos(t), rp * math.sin(t)) for t in VERTEX_AZIMUTHS),
        )
        # At home every gamma is 90 deg: q_A = beta + 90, q_B = beta - 90 (beta = vertex azimuth).
        home: list[float] = []
        for beta in VERTEX_AZIMUTHS:
            home.append((beta + math.pi / 2) % (2 * math.pi))
            home.append((beta - math.pi / 2) % (2 * math.pi))
        object.__setattr__(self, "home_angles", tuple(home))

        # The home pose must itself satisfy every constraint (gap, cone, drive limits).
        try:
            inverse(self, Pose((0.0, 0.0, self.home_height), (0.0, 0.0, 0.0, 1.0)))
        except ValueError as exc:
            key = {
                "joint cone": "joint_cone_limit",
                "drive limits": "drive_limits",
                "carriage gap": "min_carriage_gap",
            }.get(getattr(exc, "constraint", ""), "rod_length")
            raise GeometryError(key, f"home pose is not reachable: {exc}", src) from None

    # ------------------------------------------------------------------ constructors
    @classmethod
    def default(cls) -> Geometry:
        """The table-top default (docs/mechanism.md §7): R = 0.25 m, l = 0.35 m, a = 0.20 m, gap
        15 deg."""
        return cls()

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: str | None = None) -> Geometry:
        """Build from a mapping with the keys of ``config/geometry.yaml`` (angles in degrees)."""
        if not isinstance(data, Mapping):
            raise GeometryError(
                "<root>", f"must be a mapping of keys, got {type(data).__name__}", source
            )
        unknown = sorted(set(data) - set(_KEYS))
        if unknown:
            raise GeometryError(
                unknown[0], f"unknown key; allowed keys are {', '.join(sorted(_KEYS))}", source
            )
        for key in _REQUIRED:
            if key not in data:
                raise GeometryError(key, f"missing ({_KEYS[key]})", source)

        def angle(key: str, default: float | None) -> float | None:
            if key not in data:
                return default
            v = data[key]
            if v is None:
                return None
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise GeometryError(key, f"must be a number of degrees, got {v!r}", source)
            return math.radians(float(v))

        gap = angle("min_carriage_gap_deg", math.radians(15.0))
        if gap is None:
            raise GeometryError(
                "min_carriage_gap_deg", "must be a number of degrees, got null", source
            )
        cone = angle("joint_cone_limit_deg", math.radians(80.0))
        limits_raw = data.get("drive_limits_deg")
        limits = None
        if limits_raw is not None:
            try:
                limits = tuple(
                    (math.radians(float(lo)), math.radians(float(hi))) for lo, hi in limits_raw
                )
            except (TypeError, ValueError):
                raise GeometryError(
                    "drive_limits_deg", "must be null or six [min, max] pairs in degrees", source
                ) from None
        try:
            return cls(
                ring_radius=data["ring_radius"],
                rod_length=data["rod_length"],
                platform_side=data["platform_side"],
                min_carriage_gap=gap,
                joint_cone_limit=cone,
                drive_limits=limits,
                source=source,
            )
        except GeometryError as exc:
            # Report the YAML spelling of angle keys.
            yaml_key = {
                "min_carriage_gap": "min_carriage_gap_deg",
                "joint_cone_limit": "joint_cone_limit_deg",
                "drive_limits": "drive_limits_deg",
            }.get(exc.key, exc.key)
            raise GeometryError(yaml_key, exc.rule, source) from None

    @classmethod
    def from_yaml(cls, path: str | Path) -> Geometry:
        """Load ``config/geometry.yaml``-style file; errors name the file, the key and the rule."""
        import yaml

        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as exc:
            raise GeometryError("<file>", f"cannot read: {exc.strerror}", str(p)) from None
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise GeometryError("<file>", f"not valid YAML: {exc}", str(p)) from None
        if data is None:
            raise GeometryError("<root>", "file is empty", str(p))
        return cls.from_mapping(data, source=str(p))

    def to_mapping(self) -> dict[str, Any]:
        """The YAML form of this geometry (angles in degrees), e.g. for run metadata."""
        return {
            "ring_radius": self.ring_radius,
            "rod_length": self.rod_length,
            "platform_side": self.platform_side,
            "min_carriage_gap_deg": _deg(self.min_carriage_gap),
            "joint_cone_limit_deg": (
                None if self.joint_cone_limit is None else _deg(self.joint_cone_limit)
            ),
            "drive_limits_deg": (
                None
                if self.drive_limits is None
                else [[_deg(lo), _deg(hi)] for lo, hi in self.drive_limits]
            ),
        }

    def home_pose(self) -> Pose:
        """Level pose at ``(0, 0, home_height)`` with yaw 0, where every gamma is 90 degrees."""
        return Pose((0.0, 0.0, self.home_height), (0.0, 0.0, 0.0, 1.0))


def _deg(rad: float) -> float:
    """Degrees for the YAML form, without radian round-off (15.0, not 14.999999999999998)."""
    return round(math.degrees(rad), 9)


def default_geometry_path() -> Path:
    """Path of the installed ``config/geometry.yaml`` (share/ when installed, else the source)."""
    return config_path("geometry.yaml")


def config_path(name: str) -> Path:
    """Path of the package's ``config/<name>`` (share/ when installed, else the source)."""
    from hexa_runtime.yaml_config import package_config_path

    return package_config_path(
        "hexa_kinematics", name, Path(__file__).resolve().parent.parent / "config"
    )
