"""Plant model of the six drives: analytic responses, quantisation, limits, friction, speed."""

import math
import time

import pytest

from hexa_hil_bridge.plant import (
    COUNTS_PER_REV,
    Plant,
    PlantConfigError,
    PlantParams,
    VelocityEstimator,
    home_angles,
)

DT = 0.002
ZERO6 = [0.0] * 6


def linear_params(**kw):
    """No dry friction, no voltage limit: the linear model with an analytic solution."""
    base = dict(coulomb_friction=0.0, static_friction=0.0, supply_voltage=None)
    base.update(kw)
    return PlantParams(**base)


def test_constant_torque_matches_analytic_first_order():
    # Ideal current source: J w' = tau - b w, w(t) = tau/b (1 - exp(-b t / J)).
    p = linear_params(current_loop_tau=0.0)
    plant = Plant(p, DT, ZERO6)
    J, b, tau = p.inertia, p.viscous_friction, 2.0
    worst_v = worst_q = 0.0
    for n in range(1, 1001):  # 2 s, well into the exponential (J/b = 0.9 s)
        plant.step([tau] * 6)
        t = n * DT
        e = math.exp(-b * t / J)
        w = tau / b * (1.0 - e)
        th = tau / b * (t - J / b * (1.0 - e))
        worst_v = max(worst_v, abs(plant.v[0] - w))
        worst_q = max(worst_q, abs(plant.q[0] - th))
    # Exact zero-order-hold discretisation: round-off only (stated tolerance 1e-9).
    assert worst_v < 1e-9 and worst_q < 1e-9, (worst_v, worst_q)
    assert plant.v[0] == pytest.approx(tau / b * (1 - math.exp(-b * 2.0 / J)), rel=1e-12)


def test_current_lag_matches_analytic_second_order():
    # i' = (I - i)/tau_i, J w' = k i - b w; w(0) = i(0) = 0; I below the current limit.
    tau_i = 0.004  # long lag so that it shows
    p = linear_params(current_loop_tau=tau_i, substeps=1)
    plant = Plant(p, DT, ZERO6)
    torque = 3.0
    K = torque / p.inertia  # k I / J
    a, lam = p.viscous_friction / p.inertia, 1.0 / tau_i
    A = -K / (a - lam)
    worst = 0.0
    for n in range(1, 201):
        plant.step([torque] * 6)
        t = n * DT
        w = K / a * (1 - math.exp(-a * t)) + A * (math.exp(-lam * t) - math.exp(-a * t))
        th = K / a * (t - (1 - math.exp(-a * t)) / a) + A * (
            (1 - math.exp(-lam * t)) / lam - (1 - math.exp(-a * t)) / a
        )
        worst = max(worst, abs(plant.v[3] - w), abs(plant.q[3] - th))
        assert plant.current[3] == pytest.approx(
            torque / p.torque_per_amp * (1 - math.exp(-lam * t))
        )
    assert worst < 1e-9, worst


def test_encoder_quantisation_2_pow_20():
    plant = Plant(PlantParams(), DT, ZERO6)
    step = 2 * math.pi / COUNTS_PER_REV
    plant.q = [0.0, 0.4 * step, 1.0001 * step, -0.5 * step, 2 * math.pi, -3 * 2 * math.pi]
    assert plant.encoder_counts() == [0, 0, 1, -1, COUNTS_PER_REV, -3 * COUNTS_PER_REV]
    # multi-turn: 10.25 revolutions
    plant.q = [10.25 * 2 * math.pi] * 6
    assert plant.encoder_counts()[0] == 10 * COUNTS_PER_REV + COUNTS_PER_REV // 4


def test_current_limit_saturates_joint_torque():
    p = PlantParams(supply_voltage=None)
    plant = Plant(p, DT, ZERO6)
    plant.step([50.0, -50.0, 5.0, 0.0, 0.0, 0.0])
    assert plant.saturated == [True, True, False, False, False, False]
    for _ in range(10):
        plant.step([50.0, -50.0, 5.0, 0.0, 0.0, 0.0])
    assert p.max_torque == pytest.approx(10.0)
    assert plant.torque[0] == pytest.approx(10.0, rel=1e-9)
    assert plant.torque[1] == pytest.approx(-10.0, rel=1e-9)
    assert plant.torque[2] == pytest.approx(5.0, rel=1e-9)
    assert max(abs(i) for i in plant.current) <= p.current_limit + 1e-12


def test_back_emf_limits_current_at_speed():
    p = PlantParams()  # 24 V, R 0.8 ohm, Ke N = 1 V s/rad at the joint
    plant = Plant(p, DT, ZERO6)
    plant.v = [20.0] * 6  # 20 V of back-EMF: at most (24 - 20) / 0.8 = 5 A forward
    plant.step([10.0, -10.0, 0, 0, 0, 0])
    assert plant.saturated[0] and not plant.saturated[1]
    assert plant.current[0] <= 5.0 + 1e-9
    assert plant.current[1] < -5.0  # braking against the motion: back-EMF helps
    plant.v = [60.0] * 6  # back-EMF 60 V > 24 V: never beyond the current limit
    for _ in range(5):
        plant.step([10.0, -10.0, 0.0, 0.0, 0.0, 0.0])
        assert max(abs(i) for i in plant.current) <= PlantParams().current_limit + 1e-12


def test_coulomb_friction_holds_against_small_torque_without_drift():
    p = PlantParams()
    plant = Plant(p, DT, ZERO6)
    small = 0.9 * p.static_friction
    for _ in range(2000):  # 4 s
        plant.step([small, -small, 0.0, small, 0.0, 0.0])
    assert plant.q == ZERO6 and plant.v == ZERO6  # exactly: stuck, no creep, no chatter
    big = 1.5 * p.static_friction
    for _ in range(50):
        plant.step([big] * 6)
    assert all(x > 0.0 for x in plant.q)


def test_coulomb_friction_stops_a_sliding_axis_like_the_analytic_solution():
    # J w' = -b w - Fc: stops at t = J/b ln(1 + b w0 / Fc), then stays at rest (no chatter).
    p = PlantParams(current_loop_tau=0.0)
    plant = Plant(p, DT, ZERO6)
    w0 = 2.0
    plant.v = [w0] * 6
    J, b, fc = p.inertia, p.viscous_friction, p.coulomb_friction
    t_stop = J / b * math.log(1 + b * w0 / fc)
    stopped_at = None
    signs = set()
    for n in range(1, 1500):
        plant.step(ZERO6)
        signs.add(math.copysign(1.0, plant.v[0]) if plant.v[0] else 0.0)
        if stopped_at is None and plant.v[0] == 0.0:
            stopped_at = n * DT
    assert stopped_at == pytest.approx(t_stop, abs=2 * DT)
    assert signs <= {1.0, 0.0}  # never reversed
    assert plant.v[0] == 0.0
    # distance: integral of the analytic velocity
    dist = (J / b) * (w0 + fc / b) * (1 - math.exp(-b * t_stop / J)) - fc / b * t_stop
    assert plant.q[0] == pytest.approx(dist, rel=2e-3)


def test_brake_stops_and_holds_against_full_torque():
    p = PlantParams()
    plant = Plant(p, DT, ZERO6)
    plant.v = [3.0] * 6
    for _ in range(10):
        plant.step(ZERO6, brake=True)
    assert plant.v == ZERO6
    q_held = list(plant.q)
    assert max(q_held) < 3.0 * 10 * DT
    for _ in range(500):
        plant.step([p.max_torque] * 6, brake=True)
    assert plant.q == q_held


def test_stuck_axis_ignores_torque():
    plant = Plant(PlantParams(), DT, ZERO6)
    plant.stuck[2] = True
    for _ in range(100):
        plant.step([5.0] * 6)
    assert plant.q[2] == 0.0 and plant.v[2] == 0.0
    assert plant.q[0] > 0.1


def test_velocity_estimate_follows_a_ramp():
    p = PlantParams()
    est = VelocityEstimator(DT, p.velocity_filter_tau)
    speed = 1.234
    for n in range(100):
        q = speed * n * DT
        est.update([math.floor(q * COUNTS_PER_REV / (2 * math.pi))] * 6)
    one_count = 2 * math.pi / COUNTS_PER_REV / DT
    assert est.velocity[0] == pytest.approx(speed, abs=one_count)
    est.reset()
    assert est.update([5] * 6) == ZERO6


def test_pd_moves_5_degrees_within_100_ms():
    """The drive is strong enough for the controller issue: 5 deg, 2 % band, <= 100 ms."""
    p = PlantParams()
    plant = Plant(p, DT, ZERO6)
    est = VelocityEstimator(DT, p.velocity_filter_tau)
    wn, zeta = 80.0, 0.8
    kp, kd = p.inertia * wn * wn, 2 * zeta * wn * p.inertia
    target = math.radians(5.0)
    torque = ZERO6
    trace = []
    for _ in range(250):
        counts = plant.encoder_counts()
        vel = est.update(counts)
        plant.step(torque)  # the torque computed from the previous sample: one cycle delay
        q = [c * 2 * math.pi / COUNTS_PER_REV for c in counts]
        torque = [max(-10.0, min(10.0, kp * (target - q[k]) - kd * vel[k])) for k in range(6)]
        trace.append(plant.q[0])
    outside = [n for n, x in enumerate(trace) if abs(x - target) > 0.02 * target]
    settle = (outside[-1] + 1) * DT if outside else 0.0
    assert settle <= 0.100, settle


def test_step_is_fast():
    plant = Plant(PlantParams(), DT)
    torque = [0.5, -0.3, 1.0, 2.0, 3.0, -4.0]
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(1000):
            plant.step(torque)
        best = min(best, (time.perf_counter() - t0) / 1000)
    print(f"plant step (6 axes, 2 sub-steps): {best * 1e6:.1f} us")
    assert best < 100e-6


def test_default_positions_are_home():
    plant = Plant()
    assert plant.q == pytest.approx(list(home_angles()))
    assert [round(math.degrees(x)) for x in plant.q] == [180, 0, 300, 120, 60, 240]


def test_parameters_are_validated():
    with pytest.raises(PlantConfigError, match="unknown keys"):
        PlantParams.from_mapping({"torque_konstant": 1.0})
    with pytest.raises(PlantConfigError, match="static_friction"):
        PlantParams(coulomb_friction=0.2, static_friction=0.1)
    with pytest.raises(PlantConfigError, match="gear_ratio"):
        PlantParams(gear_ratio=0.0)
    with pytest.raises(PlantConfigError, match="substeps"):
        PlantParams(substeps=0)
    with pytest.raises(PlantConfigError, match="initial_positions"):
        Plant(PlantParams(), DT, [0.0] * 5)
    assert PlantParams.from_mapping({"gear_ratio": 30}).gear_ratio == 30


def test_the_matrix_exponential_does_not_depend_on_the_pythons_sum(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Python 3.12's sum() of floats is compensated; the plant's discretisation must give the
    same bits on 3.10-3.12 (and as the C plant): it adds left to right itself."""
    import builtins
    import math as _math

    from hexa_hil_bridge import plant as pl

    a = [[-3.3333, 0.0, 0.0, 3.3333, 0.0], [0.02232, -0.001116, 0.0, 0.0, 0.02232],
         [0.0, 0.001, 0.0, 0.0, 0.0], [0.0] * 5, [0.0] * 5]  # fmt: skip
    want = repr(pl._expm(a))
    monkeypatch.setattr(builtins, "sum", lambda it, start=0: _math.fsum(it) + start)
    assert repr(pl._expm(a)) == want


def test_the_discretisation_is_the_same_on_python_3_12() -> None:
    """The same bits from a Python 3.12 interpreter, where there is one (pyenv's on these
    machines); the map is also compared with the C plant's in test_c_target."""
    import glob
    import os
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    from hexa_hil_bridge import plant as pl

    candidates = sorted(glob.glob(os.path.expanduser("~/.pyenv/versions/3.12*/bin/python3.12")))
    candidates += [c for c in (shutil.which("python3.12"),) if c]
    found = next(
        (c for c in candidates
         if subprocess.run([c, "-c", "pass"], capture_output=True).returncode == 0),
        None,
    )  # fmt: skip
    if found is None or sys.version_info[:2] == (3, 12):
        pytest.skip("no other Python 3.12 interpreter here")
    src = Path(pl.__file__).resolve()
    code = (
        "import sys, types, importlib.util\n"
        f"pkg = types.ModuleType('hb'); pkg.__path__ = [{str(src.parent)!r}]\n"
        "sys.modules['hb'] = pkg\n"
        f"sys.path.insert(0, {str(src.parents[2] / 'hexa_runtime')!r})\n"
        f"spec = importlib.util.spec_from_file_location('hb.plant', {str(src)!r})\n"
        "m = importlib.util.module_from_spec(spec); sys.modules['hb.plant'] = m\n"
        "spec.loader.exec_module(m)\n"
        "print(repr(m._expm([[-3.3333, 0.0, 3.3333], [0.02232, -0.001116, 0.0], [0.0] * 3])))\n"
    )
    out = subprocess.run([found, "-c", code], capture_output=True, text=True, check=True)
    want = repr(pl._expm([[-3.3333, 0.0, 3.3333], [0.02232, -0.001116, 0.0], [0.0] * 3]))
    assert out.stdout.strip() == want
