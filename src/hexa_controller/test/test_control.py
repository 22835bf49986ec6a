"""Unit tests of the per-drive loop (hexa_controller.control) and of the configuration."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from hexa_controller.config import AxisGains, ControllerConfig, ControllerConfigError
from hexa_controller.control import AxisLoop

DT = 0.002
YAML = Path(__file__).resolve().parents[1] / "config" / "controller.yaml"


def gains(**kw: float) -> AxisGains:
    base = dict(kp=0.0, ki=0.0, kd=0.0, kv=0.0, ka=0.0, friction_ff=0.0, derivative_tau=0.0)
    base.update(slew_limit=1e6, effort_limit=9.0, integrator_limit=9.0)
    base.update(kw)
    return AxisGains(**base)


def test_proportional_and_feedforward_terms_add_up() -> None:
    loop = AxisLoop(gains(kp=100.0, kv=2.0, ka=0.05, friction_ff=0.1, friction_ff_band=0.01))
    u = loop.update(0.01, 0.5, 4.0, 0.0, 0.0, DT)
    assert u == pytest.approx(100.0 * 0.01 + 2.0 * 0.5 + 0.05 * 4.0 + 0.1)
    loop.reset()
    # Coulomb term: a smooth sign, half size at half the band, zero at rest.
    assert loop.update(0.0, -0.005, 0.0, 0.0, 0.0, DT) == pytest.approx(2.0 * -0.005 - 0.05)
    loop.reset()
    assert loop.update(0.0, 0.0, 0.0, 0.0, 0.0, DT) == 0.0


def test_output_saturates() -> None:
    loop = AxisLoop(gains(kp=1000.0, effort_limit=9.0))
    assert loop.update(1.0, 0.0, 0.0, 0.0, 0.0, DT) == 9.0
    assert loop.limited
    assert loop.update(-1.0, 0.0, 0.0, 0.0, 0.0, DT) == -9.0


def test_slew_limit() -> None:
    loop = AxisLoop(gains(kp=1000.0, effort_limit=9.0, slew_limit=1000.0))  # 2 N·m per cycle
    out = [loop.update(1.0, 0.0, 0.0, 0.0, 0.0, DT) for _ in range(6)]
    assert out == pytest.approx([2.0, 4.0, 6.0, 8.0, 9.0, 9.0])
    down = [loop.update(-1.0, 0.0, 0.0, 0.0, 0.0, DT) for _ in range(3)]
    assert down == pytest.approx([7.0, 5.0, 3.0])


def test_integrator_accumulates_and_resets() -> None:
    loop = AxisLoop(gains(ki=100.0))
    for _ in range(10):
        u = loop.update(0.01, 0.0, 0.0, 0.0, 0.0, DT)
    assert u == pytest.approx(10 * 100.0 * 0.01 * DT)
    loop.reset()
    assert loop.integral == 0.0
    assert loop.update(0.0, 0.0, 0.0, 0.0, 0.0, DT) == 0.0


def test_anti_windup_clamping_stops_integration_in_saturation() -> None:
    loop = AxisLoop(gains(kp=2000.0, ki=500.0, effort_limit=9.0, integrator_limit=2.0))
    for _ in range(500):  # 1 s saturated at +9 N·m with a large error
        assert loop.update(0.1, 0.0, 0.0, 0.0, 0.0, DT) == 9.0
    assert loop.integral == 0.0  # nothing wound up
    # Error reverses: the output leaves the limit at once (no unwinding delay).
    assert loop.update(0.0, 0.0, 0.0, 0.002, 0.0, DT) < 0.0


def test_integrator_bounded_by_its_limit() -> None:
    loop = AxisLoop(gains(ki=1000.0, integrator_limit=0.5))
    for _ in range(1000):
        u = loop.update(0.001, 0.0, 0.0, 0.0, 0.0, DT)  # small error: never saturated
    assert loop.integral == pytest.approx(0.5)
    assert u == pytest.approx(0.5)


def test_integration_continues_when_it_pulls_out_of_the_limit() -> None:
    # Saturated low by a large negative feedforward while the error is positive: integrating
    # pulls the output back from the limit, so it is allowed.
    loop = AxisLoop(gains(kp=10.0, ki=100.0, kv=100.0, effort_limit=1.0, integrator_limit=1.0))
    assert loop.update(0.01, -1.0, 0.0, 0.0, 0.0, DT) == -1.0
    assert loop.limited
    assert loop.integral == pytest.approx(100.0 * 0.01 * DT)


def test_derivative_on_measurement_no_kick_on_setpoint_step() -> None:
    loop = AxisLoop(gains(kd=5.0, derivative_tau=0.001), derivative_source="position")
    loop.reset(0.0)
    assert loop.update(1.0, 0.0, 0.0, 0.0, 0.0, DT) == 0.0  # kp = 0: a setpoint step gives nothing


def test_derivative_filter_on_a_step_of_the_measurement() -> None:
    tau, kd, step = 0.004, 5.0, 0.001
    loop = AxisLoop(gains(kd=kd, derivative_tau=tau), derivative_source="position")
    loop.reset(0.0)
    a = 1.0 - math.exp(-DT / tau)
    u1 = loop.update(0.0, 0.0, 0.0, step, 0.0, DT)  # position steps by 1 mrad
    assert u1 == pytest.approx(-kd * a * step / DT)  # filtered impulse, not kd·step/dt
    u2 = loop.update(0.0, 0.0, 0.0, step, 0.0, DT)
    assert u2 == pytest.approx(u1 * (1.0 - a))  # then decays with exp(-dt/tau)
    # Unfiltered: the full difference quotient.
    raw = AxisLoop(gains(kd=kd, derivative_tau=0.0), derivative_source="position")
    raw.reset(0.0)
    assert raw.update(0.0, 0.0, 0.0, step, 0.0, DT) == pytest.approx(-kd * step / DT)


def test_derivative_from_measured_velocity_is_a_first_order_lag() -> None:
    tau, kd = 0.001, 4.0
    loop = AxisLoop(gains(kd=kd, derivative_tau=tau), derivative_source="velocity")
    out = [loop.update(0.0, 0.0, 0.0, 0.0, 1.0, DT) for _ in range(5)]
    expected = [-kd * (1.0 - math.exp(-(k + 1) * DT / tau)) for k in range(5)]
    assert out == pytest.approx(expected)


def test_bad_derivative_source() -> None:
    with pytest.raises(ValueError, match="derivative_source"):
        AxisLoop(gains(), derivative_source="magic")


# ---------------------------------------------------------------------- configuration


def test_yaml_equals_builtin_defaults() -> None:
    assert ControllerConfig.from_yaml(YAML) == ControllerConfig()


def test_scalars_and_lists_per_axis() -> None:
    c = ControllerConfig.from_mapping({"kp": 100, "ki": [1, 2, 3, 4, 5, 6]})
    assert c.kp == (100.0,) * 6
    assert c.axis(5).ki == 6.0
    ros = {"/**": {"ros__parameters": {"kd": 3.0}}}
    assert ControllerConfig.from_ros_params(ros).kd == (3.0,) * 6


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"kq": 1.0}, "unknown keys"),
        ({"kp": [1, 2, 3]}, "six values"),
        ({"kp": -1.0}, "kp: must be >= 0"),
        ({"kp": float("nan")}, "finite"),
        ({"kp": True}, "number"),
        ({"effort_limit": 13.0}, "12 N·m"),
        ({"integrator_limit": 10.0}, "integrator_limit"),
        ({"derivative_source": "x"}, "derivative_source"),
        ({"feedback_stale_cycles": 0}, "feedback_stale_cycles"),
        ({"enable_max_following_error": 0.5}, "smaller than"),
        ({"rate_hz": 0.0}, "rate_hz"),
    ],
)
def test_invalid_parameters_are_rejected_with_a_reason(params: dict, match: str) -> None:
    with pytest.raises(ControllerConfigError, match=match):
        ControllerConfig.from_mapping(params)


def test_yaml_errors_name_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "c.yaml"
    bad.write_text("controller:\n  ros__parameters:\n    kp: [1, 2]\n")
    with pytest.raises(ControllerConfigError, match="c.yaml: kp"):
        ControllerConfig.from_yaml(bad)
    with pytest.raises(ControllerConfigError, match="cannot read"):
        ControllerConfig.from_yaml(tmp_path / "missing.yaml")
