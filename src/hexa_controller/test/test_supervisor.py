"""Supervisor of hexa_controller: every transition, the forbidden ones, zero output."""

from __future__ import annotations

import math

import pytest

from hexa_controller.config import ControllerConfig
from hexa_controller.supervisor import (
    Commands,
    Controller,
    ControllerState,
    DriveStates,
    FaultCause,
    Setpoints,
)

S = ControllerState
DT = 0.002
Q0 = (3.14, 0.0, 5.23, 2.09, 1.05, 4.19)
ZERO = (0.0,) * 6


def fb(q: tuple[float, ...] = Q0, age: float = 0.0, v: tuple[float, ...] = ZERO) -> DriveStates:
    return DriveStates(q, v, age)


def sp(q: tuple[float, ...] = Q0, age: float = 0.0) -> Setpoints:
    return Setpoints(q, ZERO, ZERO, age)


def offset(d: float, axis: int | None = None) -> tuple[float, ...]:
    return tuple(q + d if axis is None or k == axis else q for k, q in enumerate(Q0))


def enabled(setpoint: Setpoints | None = None) -> Controller:
    c = Controller()
    c.update(setpoint, fb(), DT)
    assert c.enable()[0]
    out = c.update(setpoint, fb(), DT)
    assert out.state == S.ENABLED, out.reason
    return c


def assert_zero(out: Commands) -> None:
    assert out.efforts == ZERO
    assert all(e == 0.0 and math.copysign(1.0, e) == 1.0 for e in out.efforts)


def test_initially_disabled_with_zero_output() -> None:
    c = Controller()
    for _ in range(5):
        out = c.update(sp(offset(0.05)), fb(), DT)
        assert out.state == S.DISABLED
        assert_zero(out)
    assert out.following_error == pytest.approx((0.05,) * 6)


def test_disabled_to_enabling_to_enabled_holds_the_measured_position() -> None:
    c = Controller()
    c.update(None, fb(), DT)
    assert c.enable() == (True, "enabling")
    assert c.state == S.ENABLING
    out = c.update(None, fb(), DT)
    assert out.state == S.ENABLED and out.holding
    assert out.setpoint == Q0
    assert "holding the measured position" in out.reason
    assert [t.target for t in c.transitions] == [S.ENABLING, S.ENABLED]
    # Holding at the measured position: no effort at all.
    assert out.efforts == ZERO


def test_enable_with_a_setpoint_near_the_position_tracks_it() -> None:
    c = enabled(sp(offset(0.005)))
    out = c.update(sp(offset(0.005)), fb(), DT)
    assert not out.holding and out.setpoint == offset(0.005)
    assert all(e > 0.0 for e in out.efforts)


def test_enable_refused_when_the_setpoint_is_far() -> None:
    c = Controller()
    c.update(sp(offset(0.05, axis=3)), fb(), DT)
    c.enable()
    out = c.update(sp(offset(0.05, axis=3)), fb(), DT)
    assert out.state == S.DISABLED
    assert_zero(out)
    assert "enable refused" in out.reason and "axis 3" in out.reason


def test_enabling_waits_for_fresh_feedback_then_gives_up() -> None:
    c = Controller()
    c.enable()
    out = c.update(None, None, DT)
    assert out.state == S.ENABLING
    assert_zero(out)
    for _ in range(int(c.config.enable_timeout / DT) + 2):
        out = c.update(None, fb(age=1.0), DT)
        assert_zero(out)
    assert out.state == S.DISABLED
    assert "no fresh feedback" in out.reason


def test_enabling_then_fresh_feedback_enables() -> None:
    c = Controller()
    c.enable()
    c.update(None, fb(age=1.0), DT)
    assert c.state == S.ENABLING
    assert c.update(None, fb(), DT).state == S.ENABLED


def test_disable_from_enabled_and_enabling() -> None:
    c = enabled()
    assert c.disable()[0]
    out = c.update(sp(offset(0.001)), fb(), DT)
    assert out.state == S.DISABLED
    assert_zero(out)
    c.enable()
    assert c.state == S.ENABLING
    c.disable()
    assert c.state == S.DISABLED


def test_output_zero_and_integrators_reset_when_not_enabled() -> None:
    c = enabled(sp(offset(0.005)))
    for _ in range(50):
        c.update(sp(offset(0.005)), fb(), DT)
    assert any(loop.integral != 0.0 for loop in c.loops)
    c.disable()
    assert all(loop.integral == 0.0 and loop.effort == 0.0 for loop in c.loops)
    assert_zero(c.update(sp(offset(0.005)), fb(), DT))


@pytest.mark.parametrize("where", ["setpoints", "states", "velocity", "age"])
def test_nan_goes_to_fault_within_one_cycle(where: str) -> None:
    c = enabled(sp())
    c.update(sp(), fb(), DT)
    bad_q = tuple(math.nan if k == 2 else q for k, q in enumerate(Q0))
    s, f = sp(), fb()
    if where == "setpoints":
        s = Setpoints(bad_q)
    elif where == "states":
        f = fb(bad_q)
    elif where == "velocity":
        f = fb(v=(0.0, math.inf, 0.0, 0.0, 0.0, 0.0))
    else:
        f = fb(age=math.nan)
    out = c.update(s, f, DT)
    assert out.state == S.FAULT
    assert_zero(out)
    assert "NaN or inf" in out.reason
    # Reset is refused while the NaN persists, accepted once it is gone.
    ok, why = c.reset()
    assert not ok and "NaN" in why
    c.update(sp(), fb(), DT)
    assert c.reset()[0]
    assert c.state == S.DISABLED


def test_nan_while_disabled_is_a_fault_too() -> None:
    c = Controller()
    out = c.update(Setpoints((math.nan,) * 6), fb(), DT)
    assert out.state == S.FAULT


def test_following_error_fault() -> None:
    c = enabled(sp())
    bound = c.config.max_following_error
    out = c.update(sp(), fb(offset(-0.9 * bound)), DT)
    assert out.state == S.ENABLED
    out = c.update(sp(), fb(offset(-1.1 * bound, axis=4)), DT)
    assert out.state == S.FAULT
    assert_zero(out)
    assert "following error of axis 4" in out.reason
    assert c.causes & FaultCause.FOLLOWING_ERROR
    # An event: reset is accepted at once (fresh feedback), back to DISABLED, not ENABLED.
    assert c.reset()[0] and c.state == S.DISABLED


def test_stale_feedback_fault_after_n_cycles() -> None:
    c = enabled(sp())
    n = c.config.feedback_stale_cycles
    old = c.config.feedback_max_age + 0.001
    for _ in range(n - 1):
        out = c.update(sp(), fb(age=old), DT)
        assert out.state == S.ENABLED
    out = c.update(sp(), fb(age=old), DT)
    assert out.state == S.FAULT
    assert_zero(out)
    assert "stale" in out.reason
    assert not c.reset()[0]  # still stale
    c.update(sp(), None, DT)
    assert not c.reset()[0]  # missing is stale too
    c.update(sp(), fb(), DT)
    assert c.reset()[0]


def test_missing_feedback_counts_as_stale() -> None:
    c = enabled(sp())
    for _ in range(c.config.feedback_stale_cycles):
        out = c.update(sp(), None, DT)
    assert out.state == S.FAULT


def test_setpoint_jump_fault() -> None:
    c = enabled(sp())
    step = c.config.max_setpoint_step
    assert c.update(sp(offset(0.9 * step)), fb(), DT).state == S.ENABLED
    out = c.update(sp(offset(0.9 * step + 1.1 * step, axis=1)), fb(), DT)
    assert out.state == S.FAULT
    assert_zero(out)
    assert "jumped" in out.reason and "axis 1" in out.reason


def test_stale_setpoint_holds_the_last_one() -> None:
    c = enabled(sp())
    c.update(sp(offset(0.01)), fb(), DT)
    out = c.update(sp(offset(0.02), age=1.0), fb(), DT)
    assert out.state == S.ENABLED and out.holding
    assert out.setpoint == pytest.approx(offset(0.01))
    # A fresh setpoint far from the hold position is a jump.
    out = c.update(sp(offset(0.5)), fb(), DT)
    assert out.state == S.FAULT


def test_estop_latches_from_every_state_until_reset() -> None:
    for make in (Controller, enabled):
        c = make()
        c.update(None, fb(), DT)
        assert c.estop()[0]
        out = c.update(sp(), fb(), DT)
        assert out.state == S.ESTOP
        assert_zero(out)
        # Latched: enable is refused, faults do not leave it, time does not release it.
        ok, why = c.enable()
        assert not ok and "reset first" in why
        for _ in range(100):
            assert c.update(sp(), fb(), DT).state == S.ESTOP
        assert c.update(Setpoints((math.nan,) * 6), fb(), DT).state == S.ESTOP
        assert not c.reset()[0]  # NaN present
        c.update(sp(), fb(), DT)
        assert c.reset() == (True, "reset")
        assert c.state == S.DISABLED


def test_estop_from_fault() -> None:
    c = enabled(sp())
    c.update(sp(), fb(offset(1.0)), DT)
    assert c.state == S.FAULT
    c.estop()
    assert c.state == S.ESTOP
    assert c.update(sp(), fb(), DT).state == S.ESTOP


def test_forbidden_transitions() -> None:
    c = enabled(sp())
    c.update(sp(), fb(offset(1.0)), DT)
    assert c.state == S.FAULT
    ok, why = c.enable()  # FAULT -> ENABLING/ENABLED: no
    assert not ok and "reset first" in why and c.state == S.FAULT
    assert c.update(sp(), fb(), DT).state == S.FAULT  # a fault does not clear itself
    c.disable()
    assert c.state == S.FAULT  # disable does not clear a fault
    c.reset()
    assert c.state == S.DISABLED  # reset never goes further than DISABLED
    assert c.reset() == (True, "nothing to reset (DISABLED)")
    # Reset in ENABLED does nothing.
    c2 = enabled()
    c2.reset()
    assert c2.state == S.ENABLED
    # Every transition was recorded with a reason.
    assert all(t.reason for t in c.transitions)


def test_enable_is_idempotent() -> None:
    c = enabled()
    assert c.enable() == (True, "already ENABLED")
    assert c.state == S.ENABLED


def test_bad_dt_and_bad_vector_length() -> None:
    c = Controller()
    with pytest.raises(ValueError, match="dt"):
        c.update(None, None, 0.0)
    with pytest.raises(ValueError, match="6 values"):
        c.update(Setpoints((0.0,) * 5), None, DT)


def test_first_enabled_cycle_is_bumpless() -> None:
    cfg = ControllerConfig.from_mapping({"slew_limit": 1000.0})
    c = Controller(cfg)
    c.update(sp(offset(0.009)), fb(), DT)
    c.enable()
    out = c.update(sp(offset(0.009)), fb(), DT)
    assert out.state == S.ENABLED
    assert max(abs(e) for e in out.efforts) <= 1000.0 * DT + 1e-12  # slew from zero


def test_diagnostics_keys() -> None:
    c = enabled()
    d = c.diagnostics()
    assert d["state"] == "ENABLED" and "reason" in d


def _twin(config: ControllerConfig) -> Controller:
    c = Controller(config)
    c.enable()
    c.update(sp(), fb(), DT)
    assert c.state == ControllerState.ENABLED
    return c


def test_latency_compensation_predicts_feedback_and_setpoint_by_their_age() -> None:
    v = tuple(0.2 * (k + 1) for k in range(6))
    age_fb, age_sp = 0.004, 0.003
    late = _twin(ControllerConfig(latency_compensation=True))
    fresh = _twin(ControllerConfig(latency_compensation=True))
    q_late = tuple(a + 0.001 for a in Q0)
    out_late = late.update(Setpoints(Q0, v, None, age_sp), DriveStates(q_late, v, age_fb), DT)
    # The same cycle with the inputs already moved forward by their ages, at age 0.
    out_fresh = fresh.update(
        Setpoints(tuple(a + b * age_sp for a, b in zip(Q0, v, strict=True)), v, None, 0.0),
        DriveStates(tuple(a + b * age_fb for a, b in zip(q_late, v, strict=True)), v, 0.0),
        DT,
    )
    assert out_late.efforts == pytest.approx(out_fresh.efforts, abs=1e-12)
    assert any(abs(e) > 1e-3 for e in out_late.efforts)
    # Off: the ages are ignored, and the output differs.
    off = _twin(ControllerConfig(latency_compensation=False))
    out_off = off.update(Setpoints(Q0, v, None, age_sp), DriveStates(q_late, v, age_fb), DT)
    assert out_off.efforts != pytest.approx(out_late.efforts, abs=1e-6)
    with pytest.raises(ValueError, match="latency_compensation"):
        ControllerConfig(latency_compensation="yes")  # type: ignore[arg-type]


def test_setpoint_alignment_takes_the_error_at_the_feedbacks_sample_time() -> None:
    """A moving setpoint stamped 10 ms after the feedback was sampled: aligned, the controller
    sees the error of the feedback's time (here zero), not that plus v·10 ms."""
    v = tuple(0.5 + 0.1 * k for k in range(6))
    t_fb, lag = 100.0, 0.010
    q_then = Q0  # the drives were exactly on the setpoint when sampled
    sp_now = tuple(a + b * lag for a, b in zip(Q0, v, strict=True))  # the setpoint 10 ms later

    def run(config: ControllerConfig) -> Commands:
        c = _twin(config)
        return c.update(
            Setpoints(sp_now, v, ZERO, 0.0, t_fb + lag), DriveStates(q_then, v, lag, t_fb), DT
        )

    aligned = run(ControllerConfig())
    assert max(abs(e) for e in aligned.following_error) < 1e-12
    plain = run(ControllerConfig(align_setpoint=False))
    assert plain.following_error == pytest.approx([b * lag for b in v], abs=1e-12)
    # The kp kick of v·lag is gone from the output: kp·v·lag is 0.8-1.6 N·m here.
    kp = ControllerConfig().kp[0]
    for a, p, b in zip(aligned.efforts, plain.efforts, v, strict=True):
        assert p - a == pytest.approx(kp * b * lag, rel=0.05)
    # The hold setpoint (and so the jump check) is the setpoint itself, not the aligned one.
    assert aligned.setpoint == pytest.approx(sp_now, abs=1e-12)
    # The shift is clamped to ±setpoint_max_age: a feedback stamp 10 s old moves it only 50 ms.
    c = _twin(ControllerConfig())
    far = c.update(Setpoints(sp_now, v, ZERO, 0.0, t_fb + 10.0), DriveStates(Q0, v, 0.0, t_fb), DT)
    lim = ControllerConfig().setpoint_max_age
    want = [a - b * lim - q for a, b, q in zip(sp_now, v, Q0, strict=True)]
    assert list(far.following_error) == pytest.approx(want, abs=1e-12)
    # Without stamps nothing is aligned.
    c = _twin(ControllerConfig())
    out = c.update(Setpoints(sp_now, v, ZERO, 0.0), DriveStates(q_then, v, lag), DT)
    assert out.following_error == pytest.approx(plain.following_error, abs=1e-12)
    with pytest.raises(ValueError, match="align_setpoint"):
        ControllerConfig(align_setpoint=1)  # type: ignore[arg-type]


def test_setpoint_acceleration_from_consecutive_setpoints_feeds_ka() -> None:
    """Setpoints without accelerations: a = dv/dt of consecutive stamps drives ka·a."""
    a = tuple(2.0 + k for k in range(6))  # rad/s²
    cfg = ControllerConfig(align_setpoint=False)
    c = _twin(cfg)
    ref = _twin(ControllerConfig(align_setpoint=False, setpoint_acceleration_from_velocity=False))
    t = 50.0
    v0 = tuple(0.1 for _ in range(6))
    first = Setpoints(Q0, v0, None, 0.0, t)
    c.update(first, fb(v=v0), DT)
    ref.update(first, fb(v=v0), DT)
    v1 = tuple(x + y * DT for x, y in zip(v0, a, strict=True))
    second = Setpoints(Q0, v1, None, 0.0, t + DT)
    out = c.update(second, fb(v=v1), DT)
    out_ref = ref.update(second, fb(v=v1), DT)
    ka = cfg.ka[0]
    for e, r, acc in zip(out.efforts, out_ref.efforts, a, strict=True):
        assert e - r == pytest.approx(ka * acc, rel=1e-6)
    # The same setpoint again (no new message): the estimate is held, not zeroed.
    again = c.update(second, fb(v=v1), DT)
    again_ref = ref.update(second, fb(v=v1), DT)
    for e, r, acc in zip(again.efforts, again_ref.efforts, a, strict=True):
        assert e - r == pytest.approx(ka * acc, rel=1e-6)
    # A gap longer than setpoint_max_age: no estimate across it.
    late = Setpoints(Q0, v0, None, 0.0, t + 1.0)
    out = c.update(late, fb(v=v0), DT)
    out_ref = ref.update(late, fb(v=v0), DT)
    assert out.efforts == pytest.approx(out_ref.efforts, abs=1e-12)
