"""Plant model of the six ring drives, as the simulated C2000 target drives them (ROS-free).

Each axis is one carriage on the ring, driven through a gear by a DC (or FOC-controlled brushless)
motor. State per axis: motor current ``i`` [A], drive angle ``q`` [rad] (the carriage azimuth,
multi-turn, continuous) and its rate ``v`` [rad/s]. All torques are joint-side, about the ring axis
[N·m], the same quantity as ``effort`` on the CAN bus and on ROS topics.

Model (per axis, SI units, ``N`` = gear ratio motor/joint, ideal gear):

* Current: the target's current loop (a PI loop on the DSP, not modelled in detail) makes the
  current follow its reference with a first-order lag ``tau_i`` (``current_loop_tau``):
  ``di/dt = (i_ref - i) / tau_i``; ``tau_i = 0`` is an ideal current source. This replaces the
  R-L winding dynamics (L/R is inside the current loop). ``i_ref = effort / (N Kt)``, clamped to
  ``±current_limit`` and, when ``supply_voltage`` is set, to what the bridge can drive against the
  back-EMF: ``|R i + Ke N v| <= V`` (``Ke = Kt`` in SI). A clamped axis reports ``saturated``.
* Mechanics: ``J dv/dt = N Kt i - b v + tau_f`` with ``J = load_inertia + N² rotor_inertia``
  (carriage + rods about the ring axis, plus the reflected rotor), viscous friction ``b`` and the
  set-valued dry friction ``tau_f`` (Coulomb ``Fc`` while sliding, up to ``Fs`` (stiction) at
  rest). ``dq/dt = v``.
* Brake: a spring-applied holding brake is a dry-friction brake; engaged, it adds
  ``brake_torque`` to both ``Fc`` and ``Fs``, so it stops the axis within a few steps and then holds
  it exactly, without chatter (see the friction step below).

Integration: fixed step ``h = dt / substeps``. Inside a sub-step the inputs (current reference and
dry-friction torque) are held; the linear part (current lag, inertia, viscous friction) is
integrated *exactly* (zero-order-hold discretisation, a matrix exponential computed once), so the
scheme is stable for any ``h`` and matches the analytic solution of the linear model to round-off.
Dry friction is treated implicitly (the usual event-free stick/slip step): the velocity the axis
would reach without dry friction, ``v_free``, is compared with the velocity change that the
largest available friction torque could cause in ``h``; if friction can absorb it, the axis sticks
(``v = 0`` exactly, position held) — otherwise the friction torque is ``-sign(v_free)·Fc``. An axis
at rest with ``|drive torque| <= Fs`` therefore stays at rest exactly (no chatter, no drift).

Sensors (what the C2000 reads, used by :mod:`hexa_hil_bridge.firmware`):

* :func:`encoder_counts`: an absolute multi-turn encoder on the drive angle, ``2^20`` counts per
  revolution of ``q``, quantised like an encoder does: ``floor(q · cpr / 2π)``.
* :class:`VelocityEstimator`: the firmware's velocity estimate, the encoder difference over one
  control period passed through a first-order low-pass filter with time constant
  ``velocity_filter_tau`` (``v_k = v_{k-1} + a (Δcounts·2π/(cpr·dt) - v_{k-1})``,
  ``a = 1 - exp(-dt/tau)``; ``tau = 0`` is the raw difference). Quantisation of the raw
  difference: one count per 2 ms is 3.0 mrad/s.

Stepping is plain Python floats over the six axes (faster than numpy for six elements): one
500 Hz step of all six axes with two sub-steps takes ~11 µs here.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

from hexa_runtime.yaml_config import check_mapping

from .errors import HilBridgeError

NUM_AXES = 6
COUNTS_PER_REV = 1 << 20
TWO_PI = 2.0 * math.pi

#: Home drive angles (rad) of the default geometry, drive order A1, B1, A2, B2, A3, B3
#: (docs/mechanism.md); used when hexa_kinematics is not importable.
_FALLBACK_HOME = tuple(math.radians(d) for d in (180.0, 0.0, 300.0, 120.0, 60.0, 240.0))


class PlantConfigError(HilBridgeError, ValueError):
    """A plant parameter is missing, unknown or out of its physical range."""


@dataclass(frozen=True)
class PlantParams:
    """Parameters of one drive (the same for all six axes). Units in the field comments.

    The defaults are a table-top drive: a 24 V servo motor (Kt 0.05 N·m/A, 10 A peak) on a 20:1
    gear drives a ~0.6 kg carriage at R = 0.25 m; joint-side peak torque 10 N·m, total inertia
    0.0448 kg·m², peak acceleration ~220 rad/s² (a 5° move takes ~40 ms at full torque).
    """

    torque_constant: float = 0.05  # Kt [N·m/A] (= back-EMF constant Ke [V·s/rad])
    gear_ratio: float = 20.0  # N [-], motor angle / drive angle
    rotor_inertia: float = 1.2e-5  # Jm [kg·m²], motor side (reflected: N² Jm)
    load_inertia: float = 0.040  # [kg·m²] carriage + rods about the ring axis, joint side
    viscous_friction: float = 0.05  # b [N·m·s/rad], joint side
    coulomb_friction: float = 0.06  # Fc [N·m], joint side, while sliding
    static_friction: float = 0.08  # Fs [N·m], joint side, breakaway at rest (>= Fc)
    current_limit: float = 10.0  # [A], peak: joint torque limit N·Kt·I = 10 N·m
    current_loop_tau: float = 3.0e-4  # [s] first-order lag of the current loop (0: ideal)
    winding_resistance: float = 0.8  # R [Ω], phase-to-phase; only for the voltage limit
    supply_voltage: float | None = 24.0  # [V] bridge voltage; None: no back-EMF voltage limit
    brake_torque: float = 20.0  # [N·m] holding torque of the brake, joint side
    counts_per_rev: int = COUNTS_PER_REV  # encoder counts per revolution of the drive angle
    velocity_filter_tau: float = 1.0e-3  # [s] low-pass of the firmware's velocity estimate
    substeps: int = 2  # integration sub-steps per control period

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "supply_voltage" and value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise PlantConfigError(f"plant.{f.name}: must be a number, got {value!r}")
            if not math.isfinite(value):
                raise PlantConfigError(f"plant.{f.name}: must be finite, got {value!r}")
        positive = ("torque_constant", "gear_ratio", "current_limit", "winding_resistance")
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise PlantConfigError(f"plant.{name}: must be > 0, got {getattr(self, name)}")
        non_negative = (
            "rotor_inertia",
            "load_inertia",
            "viscous_friction",
            "coulomb_friction",
            "static_friction",
            "current_loop_tau",
            "brake_torque",
            "velocity_filter_tau",
        )
        for name in non_negative:
            if getattr(self, name) < 0.0:
                raise PlantConfigError(f"plant.{name}: must be >= 0, got {getattr(self, name)}")
        if self.inertia <= 0.0:
            raise PlantConfigError("plant: load_inertia + gear_ratio² rotor_inertia must be > 0")
        if self.static_friction < self.coulomb_friction:
            raise PlantConfigError(
                f"plant.static_friction ({self.static_friction}) must be >= coulomb_friction "
                f"({self.coulomb_friction})"
            )
        if self.supply_voltage is not None and self.supply_voltage <= 0.0:
            raise PlantConfigError(
                f"plant.supply_voltage: must be > 0 or null, got {self.supply_voltage}"
            )
        if not isinstance(self.counts_per_rev, int) or self.counts_per_rev < 2:
            raise PlantConfigError("plant.counts_per_rev: must be an integer >= 2")
        if not isinstance(self.substeps, int) or not 1 <= self.substeps <= 100:
            raise PlantConfigError(
                f"plant.substeps: must be an integer in 1..100, got {self.substeps!r}"
            )

    @property
    def inertia(self) -> float:
        """Total inertia about the ring axis, joint side [kg·m²]."""
        return self.load_inertia + self.gear_ratio**2 * self.rotor_inertia

    @property
    def torque_per_amp(self) -> float:
        """Joint torque per motor current, N·Kt [N·m/A]."""
        return self.gear_ratio * self.torque_constant

    @property
    def max_torque(self) -> float:
        """Joint-side torque at the current limit [N·m]."""
        return self.torque_per_amp * self.current_limit

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None) -> PlantParams:
        """Build from a YAML mapping (the ``plant:`` section); unknown keys are errors."""
        if data is None:
            return cls()
        known = {f.name for f in fields(cls)}
        return cls(**dict(check_mapping(data, known, PlantConfigError, section="plant")))


def home_angles() -> tuple[float, ...]:
    """Home drive angles (rad) of the default geometry (hexa_kinematics), drive order A1..B3."""
    try:
        from hexa_kinematics import Geometry
    except ImportError:  # pragma: no cover - hexa_kinematics is an exec_depend
        return _FALLBACK_HOME
    return tuple(Geometry.default().home_angles)


def _sum(values: Iterable[float]) -> float:
    """Left-to-right float sum, as the C plant adds: Python 3.12's ``sum()`` of floats is
    compensated (Neumaier) and would give other bits than 3.10/3.11 and the C."""
    total = 0.0
    for v in values:
        total += v
    return total


def _expm(a: list[list[float]]) -> list[list[float]]:
    """Matrix exponential (scaling and squaring of a Taylor series; small dense matrices)."""
    n = len(a)
    norm = max(_sum(abs(x) for x in row) for row in a)
    s = 0
    while norm > 0.5:
        norm /= 2.0
        s += 1
    scale = 2.0**-s
    m = [[x * scale for x in row] for row in a]

    def mul(x: list[list[float]], y: list[list[float]]) -> list[list[float]]:
        return [[_sum(x[i][k] * y[k][j] for k in range(n)) for j in range(n)] for i in range(n)]

    result = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    term = [row[:] for row in result]
    for k in range(1, 25):
        term = [[x / k for x in row] for row in mul(term, m)]
        result = [[result[i][j] + term[i][j] for j in range(n)] for i in range(n)]
    for _ in range(s):
        result = mul(result, result)
    return result


@dataclass(frozen=True)
class _Discrete:
    """Exact sub-step map of the linear part (state i, v, q; inputs i_ref, tau_f)."""

    ii: float  # i+ = ii·i + iu·i_ref
    iu: float
    vi: float  # v+ = vi·i + vv·v + vu·i_ref + vf·tau_f
    vv: float
    vu: float
    vf: float
    qi: float  # q+ = q + qi·i + qv·v + qu·i_ref + qf·tau_f
    qv: float
    qu: float
    qf: float


def _discretise(p: PlantParams, h: float) -> _Discrete:
    J, b, kt = p.inertia, p.viscous_friction, p.torque_per_amp
    if p.current_loop_tau > 0.0:
        lag = 1.0 / p.current_loop_tau
        # x = (i, v, q), u = (i_ref, tau_f): x' = A x + B u; expm of [[A, B], [0, 0]] * h.
        aug = [
            [-lag, 0.0, 0.0, lag, 0.0],
            [kt / J, -b / J, 0.0, 0.0, 1.0 / J],
            [0.0, 1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0],
        ]
        e = _expm([[x * h for x in row] for row in aug])
        return _Discrete(
            ii=e[0][0], iu=e[0][3],
            vi=e[1][0], vv=e[1][1], vu=e[1][3], vf=e[1][4],
            qi=e[2][0], qv=e[2][1], qu=e[2][3], qf=e[2][4],
        )  # fmt: skip
    # Ideal current source: i = i_ref during the sub-step; x = (v, q), u = (i_ref, tau_f).
    aug = [
        [-b / J, 0.0, kt / J, 1.0 / J],
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0],
    ]
    e = _expm([[x * h for x in row] for row in aug])
    return _Discrete(
        ii=0.0, iu=1.0,
        vi=0.0, vv=e[0][0], vu=e[0][2], vf=e[0][3],
        qi=0.0, qv=e[1][0], qu=e[1][2], qf=e[1][3],
    )  # fmt: skip


class Plant:
    """The six drives. ``step(torque, brake)`` advances all axes by one control period ``dt``.

    Lists of six floats: :attr:`q` (drive angle, rad), :attr:`v` (rad/s), :attr:`current` (A);
    :attr:`stuck` (fault injection: the axis ignores torque, position frozen) and, after a step,
    :attr:`saturated` (the torque request was clamped by the current or voltage limit).
    """

    def __init__(
        self,
        params: PlantParams | None = None,
        dt: float = 0.002,
        initial_positions: Sequence[float] | None = None,
    ) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise PlantConfigError(f"dt must be > 0 s, got {dt!r}")
        self.params = params if params is not None else PlantParams()
        self.dt = float(dt)
        self.h = self.dt / self.params.substeps
        self._d = _discretise(self.params, self.h)
        q0 = home_angles() if initial_positions is None else tuple(initial_positions)
        if len(q0) != NUM_AXES or not all(math.isfinite(float(x)) for x in q0):
            raise PlantConfigError(f"initial_positions: need six finite angles, got {q0!r}")
        self.q: list[float] = [float(x) for x in q0]
        self.v: list[float] = [0.0] * NUM_AXES
        self.current: list[float] = [0.0] * NUM_AXES
        self.stuck: list[bool] = [False] * NUM_AXES
        self.saturated: list[bool] = [False] * NUM_AXES
        self.time = 0.0

    @property
    def torque(self) -> list[float]:
        """Motor torque at the joint, N·Kt·i [N·m] (before friction)."""
        k = self.params.torque_per_amp
        return [k * i for i in self.current]

    def step(self, torque: Sequence[float], brake: Sequence[bool] | bool = False) -> None:
        """Advance by ``dt`` with joint torque requests ``torque`` [N·m] held over the period."""
        p, d = self.params, self._d
        brakes = [bool(brake)] * NUM_AXES if isinstance(brake, bool) else [bool(x) for x in brake]
        if len(torque) != NUM_AXES or len(brakes) != NUM_AXES:
            raise ValueError("step() needs six torques and six brake flags")
        kt, imax = p.torque_per_amp, p.current_limit
        ke_n = p.torque_constant * p.gear_ratio
        res, vbus = p.winding_resistance, p.supply_voltage
        fc0, fs0, fb = p.coulomb_friction, p.static_friction, p.brake_torque
        half_h = 0.5 * self.h
        q, v, cur = self.q, self.v, self.current
        for k in range(NUM_AXES):
            req = float(torque[k]) / kt
            if not math.isfinite(req):
                req = 0.0
            fc, fs = (fc0 + fb, fs0 + fb) if brakes[k] else (fc0, fs0)
            sat = False
            qk, vk, ik = q[k], v[k], cur[k]
            for _ in range(p.substeps):
                lo, hi = -imax, imax
                if vbus is not None:
                    # |R i + Ke N v| <= V, within the current limit (at a speed where the
                    # back-EMF alone exceeds V the bridge holds the current at its limit).
                    emf = ke_n * vk
                    lo = min(imax, max(lo, (-vbus - emf) / res))
                    hi = max(-imax, min(hi, (vbus - emf) / res))
                if req > hi:
                    iref, sat = hi, True
                elif req < lo:
                    iref, sat = lo, True
                else:
                    iref = req
                if self.stuck[k]:
                    ik = d.ii * ik + d.iu * iref
                    vk = 0.0
                    continue
                v_free = d.vi * ik + d.vv * vk + d.vu * iref
                limit = d.vf * (fs if vk == 0.0 else fc)
                if -limit <= v_free <= limit:
                    # Dry friction absorbs the motion within this sub-step: stick.
                    qk += half_h * vk
                    vk = 0.0
                else:
                    tf = -fc if v_free > 0.0 else fc
                    qk += d.qi * ik + d.qv * vk + d.qu * iref + d.qf * tf
                    vk = v_free + d.vf * tf
                ik = d.ii * ik + d.iu * iref
            q[k], v[k], cur[k] = qk, vk, ik
            self.saturated[k] = sat
        self.time += self.dt

    def encoder_counts(self) -> list[int]:
        """Absolute multi-turn encoder readings, ``floor(q · cpr / 2π)`` counts."""
        scale = self.params.counts_per_rev / TWO_PI
        return [math.floor(x * scale) for x in self.q]


class VelocityEstimator:
    """The firmware's velocity estimate: encoder difference per period, first-order low-pass."""

    def __init__(self, dt: float, tau: float, counts_per_rev: int = COUNTS_PER_REV) -> None:
        self.dt = float(dt)
        self.gain = 1.0 if tau <= 0.0 else 1.0 - math.exp(-self.dt / tau)
        self.scale = TWO_PI / (counts_per_rev * self.dt)
        self._last: list[int] | None = None
        self.velocity: list[float] = [0.0] * NUM_AXES

    def reset(self) -> None:
        self._last = None
        self.velocity = [0.0] * NUM_AXES

    def update(self, counts: Sequence[int]) -> list[float]:
        """Feed this period's encoder counts; returns the six velocity estimates [rad/s]."""
        last = self._last
        if last is not None:
            a, s = self.gain, self.scale
            self.velocity = [
                ve + a * ((c - c0) * s - ve)
                for ve, c, c0 in zip(self.velocity, counts, last, strict=True)
            ]
        self._last = list(counts)
        return self.velocity
