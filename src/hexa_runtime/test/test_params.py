"""hexa_runtime.params: the schema's checks, and the declaration with ROS ranges on a real node."""

from __future__ import annotations

import math

import pytest
import rclpy
from rclpy.parameter import Parameter

from hexa_runtime.params import Param, ParameterError, declare_parameters, ros_type

SCHEMA = {
    "rate": Param(500.0, "loop rate", "Hz", (10.0, 2000.0)),
    "queue": Param(16, "queue depth", "goals", (1, 1000)),
    "pose_rate": Param(0.0, "at most this often", "Hz", (0.0, math.inf)),
    "name": Param("x", "a name"),
    "gains": Param([1.0, 2.0], "per axis", dynamic=True),
}


def test_ros_types() -> None:
    assert [ros_type(v) for v in (True, 3, 2.5, "s", ["a"], [1.0])] == [
        "bool", "integer", "double", "string", "string[]", "double[]",
    ]  # fmt: skip
    with pytest.raises(TypeError):
        ros_type([])


def test_a_schema_entry_is_checked_when_it_is_written() -> None:
    with pytest.raises(ValueError, match="outside its range"):
        Param(5.0, "rate", range=(10.0, 20.0))
    with pytest.raises(TypeError, match="fixed numeric type"):
        Param("a", "text", range=(0.0, 1.0))
    with pytest.raises(TypeError, match="fixed numeric type"):
        Param(1.0, "dynamic", range=(0.0, 2.0), dynamic=True)


def test_check_names_the_parameter_the_value_and_the_range() -> None:
    SCHEMA["rate"].check("rate", 10.0)
    with pytest.raises(ParameterError, match=r"^parameter rate = 5.0 must be in \[10, 2000\] Hz$"):
        SCHEMA["rate"].check("rate", 5.0)
    with pytest.raises(ParameterError, match=r"\[0, inf\] Hz"):
        SCHEMA["pose_rate"].check("pose_rate", -1.0)
    SCHEMA["name"].check("name", "anything")  # no range: anything


def test_descriptors_carry_the_ranges() -> None:
    d = SCHEMA["rate"].descriptor()
    assert d.description == "loop rate" and not d.dynamic_typing
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (10, 2000)
    q = SCHEMA["queue"].descriptor().integer_range[0]
    assert (q.from_value, q.to_value) == (1, 1000)
    assert SCHEMA["pose_rate"].descriptor().floating_point_range[0].to_value == math.inf
    assert SCHEMA["gains"].descriptor().dynamic_typing
    assert not SCHEMA["name"].descriptor().floating_point_range


@pytest.fixture
def ros():  # type: ignore[no-untyped-def]
    rclpy.init()
    yield
    rclpy.shutdown()


def test_declare_gives_the_values_and_ros_enforces_the_range(ros) -> None:  # type: ignore[no-untyped-def]
    from rclpy.node import Node

    node = Node("params_ok", parameter_overrides=[Parameter("rate", value=700.0),
                                                  Parameter("gains", value=[3.0] * 6)])  # fmt: skip
    try:
        values = declare_parameters(node, SCHEMA)
        assert values == {"rate": 700.0, "queue": 16, "pose_rate": 0.0, "name": "x",
                          "gains": [3.0] * 6}  # fmt: skip
        result = node.set_parameters([Parameter("rate", value=3000.0)])[0]
        assert not result.successful and "out of range" in result.reason
        assert node.get_parameter("rate").value == 700.0
    finally:
        node.destroy_node()


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (Parameter("rate", value=5.0), r"parameter rate: .* outside its range \[10, 2000\] Hz"),
        (Parameter("queue", value=0), r"parameter queue: .* outside its range \[1, 1000\] goals"),
        (Parameter("rate", value="fast"), "parameter rate: must be of type double"),
    ],
)
def test_a_bad_value_is_a_parameter_error_naming_it(ros, override, message) -> None:  # type: ignore[no-untyped-def]
    from rclpy.node import Node

    node = Node("params_bad", parameter_overrides=[override])
    try:
        with pytest.raises(ParameterError, match=message):
            declare_parameters(node, SCHEMA)
    finally:
        node.destroy_node()
