"""One parameter schema per node: name, default (which fixes the type), unit, description, range.

A node declares its parameters from its schema (:func:`declare_parameters`: descriptors with the
description and, for a ranged number, ROS's integer or floating-point range, so ``ros2 param
describe`` shows it and ``ros2 param set`` refuses a value outside it); docs/interfaces.md and
the launch-file tests read the same schema. :meth:`Param.check` applies the range in the
ROS-free cores (a parameter file read without ROS).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rclpy.node import Node

__all__ = ["Param", "ParameterError", "declare_parameters", "ros_type"]

_INT64 = (-(2**63), 2**63 - 1)


class ParameterError(ValueError):
    """A parameter's value is outside its range, or of another type than its default."""


def ros_type(default: Any) -> str:
    """The ROS parameter type of a default, as docs/interfaces.md names it."""
    if isinstance(default, bool):
        return "bool"
    if isinstance(default, int):
        return "integer"
    if isinstance(default, float):
        return "double"
    if isinstance(default, str):
        return "string"
    if isinstance(default, (list, tuple)) and default:
        return ros_type(default[0]) + "[]"
    raise TypeError(f"no ROS parameter type for {default!r}")


@dataclass(frozen=True)
class Param:
    """One parameter. ``range``: closed [low, high] of a number (None: any value; ``math.inf``
    for an open end); ``dynamic``: the type may change from the default's (e.g. a number or a
    list of six), which ROS allows only without a range."""

    default: Any
    description: str
    unit: str = ""
    range: tuple[float, float] | None = None
    dynamic: bool = False

    def __post_init__(self) -> None:
        ros_type(self.default)  # a type ROS can hold
        if self.range is not None:
            low, high = self.range
            if self.dynamic or not isinstance(self.default, (int, float)):
                raise TypeError("a range needs a fixed numeric type")
            if isinstance(self.default, bool) or not low <= self.default <= high:
                raise ValueError(f"default {self.default!r} outside its range {self.range}")

    def range_text(self) -> str:
        """``[low, high]`` with the unit, or ``""``."""
        if self.range is None:
            return ""

        def text(v: float) -> str:
            if not math.isfinite(v):
                return "-inf" if v < 0 else "inf"
            return str(int(v)) if isinstance(self.default, int) else f"{v:g}"

        low, high = (text(v) for v in self.range)
        return f"[{low}, {high}]" + (f" {self.unit}" if self.unit else "")

    def check(self, name: str, value: Any) -> None:
        """ParameterError naming the parameter if ``value`` lies outside the range."""
        if self.range is not None and not self.range[0] <= value <= self.range[1]:
            raise ParameterError(f"parameter {name} = {value} must be in {self.range_text()}")

    def descriptor(self) -> Any:
        """The rcl_interfaces ParameterDescriptor of this parameter."""
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

        d = ParameterDescriptor(description=self.description, dynamic_typing=self.dynamic)
        if self.range is not None:
            low, high = self.range
            if isinstance(self.default, int):
                lo = _INT64[0] if low == -math.inf else int(low)
                hi = _INT64[1] if high == math.inf else int(high)
                d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=0)]
            else:
                d.floating_point_range = [
                    FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)
                ]
        return d


def declare_parameters(node: Node, schema: Mapping[str, Param]) -> dict[str, Any]:
    """Declare every parameter of ``schema`` on ``node`` and return their values.

    A value given on the command line or in a parameter file outside its range, or of another
    type, raises :class:`ParameterError` naming the parameter and what is allowed."""
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    for name, p in schema.items():
        try:
            node.declare_parameter(name, p.default, p.descriptor())
        except InvalidParameterValueException as exc:
            raise ParameterError(
                f"parameter {name}: the value given is outside its range {p.range_text()} ({exc})"
            ) from None
        except InvalidParameterTypeException as exc:
            raise ParameterError(
                f"parameter {name}: must be of type {ros_type(p.default)} ({exc})"
            ) from None
    return {name: node.get_parameter(name).value for name in schema}
