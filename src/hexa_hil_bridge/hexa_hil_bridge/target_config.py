"""The simulated target's configuration: what a TargetSim, the C firmware and ``hexa_target``
take (the YAML file ``config/target_sim.yaml`` has the same sections)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hexa_runtime.yaml_config import check_mapping, read_yaml

from . import protocol as p
from .errors import HilBridgeError
from .firmware import FaultInjection, FirmwareConfig
from .mechanism_config import MechanismConfig
from .plant import PlantParams

__all__ = ["TargetConfig", "TargetConfigError", "default_config_path"]

_TOP_KEYS = ("rate_hz", "initial_positions_deg", "plant", "mechanism", "firmware", "faults")


class TargetConfigError(HilBridgeError, ValueError):
    """The target_sim configuration (YAML or arguments) is invalid."""


@dataclass(frozen=True)
class TargetConfig:
    """Everything a TargetSim needs; the YAML file has the same sections."""

    rate_hz: float = float(p.CYCLE_HZ)
    initial_positions_deg: tuple[float, ...] | None = None  # None: home of the default geometry
    plant: PlantParams = field(default_factory=PlantParams)
    mechanism: MechanismConfig = field(default_factory=MechanismConfig)
    firmware: FirmwareConfig = field(default_factory=FirmwareConfig)
    faults: FaultInjection = field(default_factory=FaultInjection)

    def __post_init__(self) -> None:
        r = self.rate_hz
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not 1.0 <= r <= 10000.0:
            raise TargetConfigError(f"rate_hz: must be a number in 1..10000 Hz, got {r!r}")
        q0 = self.initial_positions_deg
        if q0 is not None:
            try:
                values = tuple(float(x) for x in q0)
            except (TypeError, ValueError):
                raise TargetConfigError("initial_positions_deg: need null or six angles") from None
            if len(values) != 6 or not all(math.isfinite(x) for x in values):
                raise TargetConfigError("initial_positions_deg: need null or six finite angles")
            object.__setattr__(self, "initial_positions_deg", values)
        if self.mechanism.enabled:  # one drive: the plant's motor and gear are the model's
            drive = self.mechanism.model().inertia.drive
            for name in ("gear_ratio", "torque_constant", "rotor_inertia"):
                mine, model = getattr(self.plant, name), getattr(drive, name)
                if mine != model:
                    raise TargetConfigError(
                        f"plant.{name} = {mine!r} but the mechanism's inertia file has "
                        f"drive.{name} = {model!r}: they describe the same drive, make them equal"
                    )

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None) -> TargetConfig:
        """Build from the parsed YAML; unknown keys are errors (they are typos)."""
        if data is None:
            return cls()
        check_mapping(data, _TOP_KEYS, TargetConfigError, what="<root>")
        kwargs: dict[str, Any] = {}
        if "rate_hz" in data:
            kwargs["rate_hz"] = data["rate_hz"]
        if "initial_positions_deg" in data:
            kwargs["initial_positions_deg"] = data["initial_positions_deg"]
        try:
            kwargs["plant"] = PlantParams.from_mapping(data.get("plant"))
            kwargs["mechanism"] = MechanismConfig.from_mapping(data.get("mechanism"))
            kwargs["firmware"] = FirmwareConfig.from_mapping(data.get("firmware"))
            kwargs["faults"] = FaultInjection.from_mapping(data.get("faults"))
        except ValueError as exc:
            raise TargetConfigError(str(exc)) from None
        return cls(**kwargs)

    @classmethod
    def from_yaml(cls, path: str | Path) -> TargetConfig:
        data = read_yaml(path, TargetConfigError)
        try:
            return cls.from_mapping(data)
        except TargetConfigError as exc:
            raise TargetConfigError(f"{path}: {exc}") from None


def default_config_path() -> Path:
    """The installed ``config/target_sim.yaml`` (share/ when installed, else the source)."""
    from hexa_runtime.yaml_config import package_config_path

    source = Path(__file__).resolve().parents[1] / "config"
    return package_config_path("hexa_hil_bridge", "target_sim.yaml", source)
