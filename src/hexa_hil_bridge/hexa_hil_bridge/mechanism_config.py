"""The mechanism in the simulated target's plant: the ``mechanism:`` section of target_sim.yaml.

With ``enabled: true`` the C plant drives the six carriages through the closed chain (rods,
platform and payload, under gravity), with the dynamics of ``hexa_kinematics.dynamics``: the
geometry and inertia YAML files (the package defaults unless named) and the payload that is
really on the simulated platform (the IK node's ``payload_*`` parameters are what the host
believes is there). The model reaches the C side as the fields of ``hexa_dyn_model_t``
(``mechanism.<field> = v1,v2,...``), derived once, in Python. The Python plant (the test oracle
of the independent-drive model) has no mechanism.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from hexa_runtime.yaml_config import check_mapping

from .errors import HilBridgeError

__all__ = ["MechanismConfig", "MechanismConfigError"]

SINGULAR_PIVOT = 1e-9


class MechanismConfigError(HilBridgeError, ValueError):
    """The ``mechanism:`` section is invalid."""


def _floats(name: str, value: Any, n: int) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise MechanismConfigError(f"mechanism.{name}: need {n} numbers, got {value!r}") from None
    if len(out) != n or not all(math.isfinite(v) for v in out):
        raise MechanismConfigError(f"mechanism.{name}: need {n} finite numbers, got {value!r}")
    return out


@dataclass(frozen=True)
class MechanismConfig:
    """``enabled``; ``geometry`` and ``inertia``: YAML paths (None: hexa_kinematics' defaults);
    the payload on the simulated platform: ``payload_mass`` [kg], ``payload_com`` [m] and
    ``payload_inertia`` [kg·m², ixx iyy izz ixy ixz iyz about its centre] in hexa_platform."""

    enabled: bool = False
    geometry: str | None = None
    inertia: str | None = None
    payload_mass: float = 0.0
    payload_com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    payload_inertia: tuple[float, ...] = (0.0,) * 6

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise MechanismConfigError(f"mechanism.enabled: must be true or false, got "
                                       f"{self.enabled!r}")
        for name in ("geometry", "inertia"):
            v = getattr(self, name)
            if v is not None and not isinstance(v, str):
                raise MechanismConfigError(f"mechanism.{name}: must be a file path or null")
        m = self.payload_mass
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not (
            math.isfinite(m) and m >= 0.0
        ):
            raise MechanismConfigError(f"mechanism.payload_mass: must be a number >= 0 kg, "
                                       f"got {m!r}")
        object.__setattr__(self, "payload_com", _floats("payload_com", self.payload_com, 3))
        object.__setattr__(self, "payload_inertia",
                           _floats("payload_inertia", self.payload_inertia, 6))
        if self.enabled:
            self.model()  # every rule of the model, checked now

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None) -> MechanismConfig:
        if data is None:
            return cls()
        keys = ("enabled", "geometry", "inertia", "payload_mass", "payload_com",
                "payload_inertia")
        check_mapping(data, keys, MechanismConfigError, section="mechanism")
        return cls(**dict(data))

    def model(self) -> Any:
        """The ``hexa_kinematics.dynamics.DynamicsModel`` of this section."""
        from hexa_kinematics import Geometry
        from hexa_kinematics.dynamics import DynamicsModel, Inertia, Payload

        try:
            g = Geometry.from_yaml(self.geometry) if self.geometry else Geometry.default()
            ine = Inertia.from_yaml(self.inertia) if self.inertia else Inertia.default()
            c = self.payload_com
            i = self.payload_inertia
            tensor = (i[0], i[1], i[2], i[3], i[4], i[5])
            pay = Payload(self.payload_mass, (c[0], c[1], c[2]), tensor)
            return DynamicsModel(g, ine).with_payload(pay)
        except ValueError as exc:
            raise MechanismConfigError(f"mechanism: {exc}") from None

    def c_items(self) -> list[tuple[str, str]]:
        """The ``key = value`` pairs of the C target (``mechanism.enabled`` and the model)."""
        items = [("mechanism.enabled", "true" if self.enabled else "false")]
        if self.enabled:
            for name, values in self.model().c_fields(SINGULAR_PIVOT).items():
                items.append((f"mechanism.{name}", ",".join(repr(float(v)) for v in values)))
        return items
