"""Supervisor state machine and the step function of the hexa controller (ROS-free).

:class:`Controller` owns six :class:`~hexa_controller.control.AxisLoop` and the state machine;
:meth:`Controller.update` is the whole control cycle, ``update(setpoints, states, dt) ->
Commands``. It reads no clock (``dt`` and the inputs' ages and stamps are arguments), so the same
code runs in real time, in lockstep and in bag regression. Not thread-safe: the node serialises
calls with one lock.

States DISABLED, ENABLING, ENABLED, FAULT, ESTOP; every transition and every refusal has a reason
(:attr:`Controller.reason`, :attr:`Controller.transitions`). Outside ENABLED the output is exactly
0.0 N·m and the hold setpoint follows the measured position, so enabling never jumps. Faults:
following error, stale feedback, NaN/inf in the inputs, a setpoint jump; the cycle that sees
the cause already returns zeros. The state diagram, the setpoint rules (hold, alignment to the
feedback's stamp, acceleration from consecutive setpoints, latency compensation) and every
threshold: docs/control.md, "Supervisor" and "Time alignment and acceleration feedforward".

The steady ENABLED cycle also exists in C (``_fastctl.c``: the same results bit for bit, a test
holds the two to that); it declines every other cycle, which this module then runs.
``HEXA_CONTROLLER_PURE=1`` runs this module's Python for every cycle.
"""

from __future__ import annotations

import enum
import math
import os
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .config import NUM_AXES, ControllerConfig
from .control import AxisLoop

if TYPE_CHECKING:
    from ._fastctl import Cycle

__all__ = [
    "Commands",
    "Controller",
    "ControllerState",
    "DriveStates",
    "FaultCause",
    "Setpoints",
    "Transition",
]

_ZERO = (0.0,) * NUM_AXES


class ControllerState(enum.Enum):
    DISABLED = "DISABLED"
    ENABLING = "ENABLING"
    ENABLED = "ENABLED"
    FAULT = "FAULT"
    ESTOP = "ESTOP"


class FaultCause(enum.Flag):
    NONE = 0
    FOLLOWING_ERROR = enum.auto()
    FEEDBACK_STALE = enum.auto()
    NONFINITE = enum.auto()
    SETPOINT_JUMP = enum.auto()


_PERSISTENT = FaultCause.FEEDBACK_STALE | FaultCause.NONFINITE


@dataclass(frozen=True)
class Setpoints:
    """Drive setpoints (order A1, B1, A2, B2, A3, B3). ``age``: s since they were produced."""

    positions: Sequence[float]  # rad
    velocities: Sequence[float] | None = None  # rad/s (None: zero)
    accelerations: Sequence[float] | None = None  # rad/s² (None: zero, or estimated)
    age: float = 0.0  # s
    #: s, the time the setpoint is for (header stamp), on the clock of DriveStates.stamp;
    #: None: unknown (no alignment, no acceleration estimate)
    stamp: float | None = None
    #: N·m at the drive shaft: the torque the motion needs (the setpoints' ``effort``, from the
    #: inverse dynamics), fed forward when ``effort_feedforward`` is on; None: zero
    efforts: Sequence[float] | None = None


@dataclass(frozen=True)
class DriveStates:
    """Measured drive states. ``age``: s since they were received (now - receive stamp)."""

    positions: Sequence[float]  # rad, continuous
    velocities: Sequence[float]  # rad/s
    age: float = 0.0  # s
    stamp: float | None = None  #: s, when the feedback was sampled (header stamp); None: unknown


@dataclass(frozen=True)
class Commands:
    """Output of one cycle."""

    efforts: tuple[float, ...]  #: N·m, six; exactly 0.0 unless ENABLED
    state: ControllerState
    following_error: tuple[float, ...]  #: rad, active setpoint - measured position (0 if unknown)
    setpoint: tuple[float, ...]  #: rad, the active position setpoint (hold or external)
    holding: bool  #: the active setpoint is the hold setpoint (no fresh external setpoint)
    saturated: tuple[bool, ...]  #: the output of that axis was limited this cycle
    reason: str  #: reason of the last transition (or refusal)


@dataclass(frozen=True)
class Transition:
    time: float  #: s, the controller's own time (sum of dt)
    source: ControllerState
    target: ControllerState
    reason: str


def _finite(values: Sequence[float] | None) -> bool:
    return values is None or all(map(math.isfinite, values))


def _vec(name: str, values: Sequence[float] | None) -> tuple[float, ...] | None:
    if values is None:
        return None
    out = tuple(map(float, values))
    if len(out) != NUM_AXES:
        raise ValueError(f"{name}: need {NUM_AXES} values, got {len(out)}")
    return out


def _fast_cycle(controller: Controller) -> Cycle | None:
    """The C version of the steady ENABLED cycle (``_fastctl``), or None: not built, or
    ``HEXA_CONTROLLER_PURE=1`` (this module's Python then runs every cycle)."""
    if os.environ.get("HEXA_CONTROLLER_PURE", "") not in ("", "0"):
        return None
    try:
        from ._fastctl import Cycle
    except ImportError:
        return None
    gains = [loop.gains for loop in controller.loops]
    if any(type(v) is not float for g in gains for v in vars(g).values()):
        return None  # int gains (a config built in code): Python keeps the ints, C would not
    c = controller.config
    return Cycle(
        gains,
        c.derivative_source == "position",
        c.feedback_max_age,
        c.setpoint_max_age,
        c.max_setpoint_step,
        c.max_following_error,
        c.latency_compensation,
        c.align_setpoint,
        c.setpoint_acceleration_from_velocity,
        Commands,
        ControllerState.ENABLED,
        FaultCause.NONE,
        _ZERO,
    )


class Controller:
    """Six position loops under the supervisor (see the module docstring)."""

    def __init__(self, config: ControllerConfig | None = None, history: int = 100) -> None:
        self.config = config if config is not None else ControllerConfig()
        c = self.config
        self.loops = [AxisLoop(c.axis(k), c.derivative_source) for k in range(NUM_AXES)]
        self.state = ControllerState.DISABLED
        self.reason = "initial state"
        self.transitions: deque[Transition] = deque(maxlen=history)
        self.causes = FaultCause.NONE  #: causes of the current FAULT (latched)
        self.present = FaultCause.NONE  #: persistent causes seen in the latest update
        self.time = 0.0
        self.cycles = 0
        self._stale = 0
        self._enabling_since = 0.0
        self._hold: tuple[float, ...] | None = None  # active position setpoint while ENABLED
        # the last setpoint with a stamp (stamp, velocities) and the acceleration estimated from it
        self._sp_prev: tuple[float, tuple[float, ...]] | None = None
        self._sp_acc: tuple[float, ...] = (0.0,) * NUM_AXES
        self._last_q: tuple[float, ...] | None = None
        self._fast = _fast_cycle(self)

    # ------------------------------------------------------------------ requests
    def enable(self) -> tuple[bool, str]:
        """Request enabling; (accepted, message). ENABLED follows once the checks pass."""
        s = self.state
        if s in (ControllerState.FAULT, ControllerState.ESTOP):
            return False, f"cannot enable in {s.value} ({self.reason}); reset first"
        if s in (ControllerState.ENABLING, ControllerState.ENABLED):
            return True, f"already {s.value}"
        self._enabling_since = self.time
        self._go(ControllerState.ENABLING, "enable requested")
        return True, "enabling"

    def disable(self) -> tuple[bool, str]:
        s = self.state
        if s in (ControllerState.ENABLING, ControllerState.ENABLED):
            self._go(ControllerState.DISABLED, "disable requested")
            return True, "disabled"
        return True, f"nothing to disable ({s.value})"

    def estop(self) -> tuple[bool, str]:
        """E-stop: zero output from the next update on, latched until :meth:`reset`."""
        if self.state != ControllerState.ESTOP:
            self._go(ControllerState.ESTOP, "e-stop requested (latched until reset)")
        return True, "e-stop latched"

    def reset(self) -> tuple[bool, str]:
        """Leave FAULT or ESTOP for DISABLED, if no persistent cause is present."""
        s = self.state
        if s not in (ControllerState.FAULT, ControllerState.ESTOP):
            return True, f"nothing to reset ({s.value})"
        if self.present:
            return False, f"cannot reset {s.value}: {self._describe(self.present)} still present"
        self.causes = FaultCause.NONE
        self._go(ControllerState.DISABLED, f"reset from {s.value}")
        return True, "reset"

    # ------------------------------------------------------------------ the cycle
    def update(
        self, setpoints: Setpoints | None, states: DriveStates | None, dt: float
    ) -> Commands:
        """One control cycle (``dt`` s since the last call; setpoints/states may be None)."""
        sp = setpoints
        st = states
        return self.update_values(
            None if sp is None else sp.positions,
            None if sp is None else sp.velocities,
            None if sp is None else sp.accelerations,
            0.0 if sp is None else sp.age,
            None if sp is None else sp.stamp,
            None if st is None else st.positions,
            None if st is None else st.velocities,
            0.0 if st is None else st.age,
            None if st is None else st.stamp,
            dt,
            None if sp is None else sp.efforts,
        )

    def update_values(
        self,
        sp_positions: Sequence[float] | None,
        sp_velocities: Sequence[float] | None,
        sp_accelerations: Sequence[float] | None,
        sp_age: float,
        sp_stamp: float | None,
        positions: Sequence[float] | None,
        velocities: Sequence[float] | None,
        age: float,
        stamp: float | None,
        dt: float,
        sp_efforts: Sequence[float] | None = None,
    ) -> Commands:
        """:meth:`update` with the fields of :class:`Setpoints` and :class:`DriveStates` as
        arguments, without building those objects (the node's cycle): ``sp_positions`` None
        means no setpoints (the other ``sp_`` values are then ignored), ``positions`` None no
        drive states (``velocities``, ``age`` and ``stamp`` ignored)."""
        if not self.config.effort_feedforward:
            sp_efforts = None
        fast = self._fast
        if fast is not None:  # the steady ENABLED cycle in C; None: it declined, changed nothing
            cmd = fast.update(
                self,
                sp_positions,
                sp_velocities,
                sp_accelerations,
                sp_age,
                sp_stamp,
                positions,
                velocities,
                age,
                stamp,
                dt,
                sp_efforts,
            )
            if cmd is not None:
                return cmd
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        c = self.config
        self.time += dt
        self.cycles += 1
        have_states = positions is not None
        have_sp = sp_positions is not None
        q = qd = None
        if have_states:
            q = _vec("states.positions", positions)
            qd = _vec("states.velocities", velocities)
        sp = spv = spa = None
        if have_sp:
            sp = _vec("setpoints.positions", sp_positions)
            spv = _vec("setpoints.velocities", sp_velocities)
            spa = _vec("setpoints.accelerations", sp_accelerations)
        else:
            sp_age, sp_stamp = math.inf, None
        # ---- causes present in these inputs
        nonfinite: list[str] = []
        if have_states and not (_finite(q) and _finite(qd) and math.isfinite(age)):
            nonfinite.append("states")
        if have_sp and not (
            _finite(sp) and _finite(spv) and _finite(spa) and not math.isnan(sp_age)
        ):
            nonfinite.append("setpoints")
        fresh = have_states and not nonfinite and age <= c.feedback_max_age
        self._stale = 0 if fresh else self._stale + 1
        present = FaultCause.NONE
        if nonfinite:
            present |= FaultCause.NONFINITE
        if not fresh:
            present |= FaultCause.FEEDBACK_STALE
        self.present = present
        if q is not None and not nonfinite:
            self._last_q = q
        sp_fresh = sp is not None and "setpoints" not in nonfinite and sp_age <= c.setpoint_max_age

        s = self.state
        if nonfinite and s in (
            ControllerState.DISABLED,
            ControllerState.ENABLING,
            ControllerState.ENABLED,
        ):
            self._fault(FaultCause.NONFINITE, f"NaN or inf in the {' and '.join(nonfinite)}")
            return self._zero(None)

        if s == ControllerState.ENABLING:
            if not fresh:
                waited = self.time - self._enabling_since
                if waited > c.enable_timeout:
                    self._go(
                        ControllerState.DISABLED,
                        f"enable refused: no fresh feedback within {c.enable_timeout:g} s",
                    )
                return self._zero(sp if sp_fresh else None)
            assert q is not None and qd is not None
            if sp_fresh:
                assert sp is not None
                gap = [a - b for a, b in zip(sp, q, strict=True)]
                k = max(range(NUM_AXES), key=lambda i: abs(gap[i]))
                if abs(gap[k]) > c.enable_max_following_error:
                    self._go(
                        ControllerState.DISABLED,
                        f"enable refused: setpoint of axis {k} is {gap[k]:+.4f} rad from its "
                        f"position (limit {c.enable_max_following_error:g} rad); "
                        "move the setpoint to the position first",
                    )
                    return self._zero(sp)
                self._hold = sp
                why = "setpoint within tolerance of the position"
            else:
                self._hold = q
                why = "no fresh setpoint: holding the measured position"
            for loop, qk, vk in zip(self.loops, q, qd, strict=True):
                loop.reset(qk, vk, 0.0)
            self._go(ControllerState.ENABLED, f"enabled ({why})")
            s = self.state
            # fall through: the first enabled cycle computes an output

        if s != ControllerState.ENABLED:
            return self._zero(sp if sp_fresh else None)

        # ---- ENABLED
        assert self._hold is not None
        if not fresh:
            if self._stale >= c.feedback_stale_cycles or self._last_q is None:
                self._fault(
                    FaultCause.FEEDBACK_STALE,
                    f"feedback stale for {self._stale} cycles "
                    f"(older than {c.feedback_max_age:g} s)",
                )
                return self._zero(None)
            # Stale but within the allowance: the last measurement stands in.
        if q is None or qd is None:
            q, qd = self._last_q, (0.0,) * NUM_AXES
        assert q is not None and qd is not None
        if c.latency_compensation and fresh and age > 0.0:
            q = tuple(a + v * age for a, v in zip(q, qd, strict=True))
        shift = 0.0  # s: from the setpoint's time to the feedback's (align_setpoint)
        if sp_fresh:
            assert sp is not None
            target = sp
            vel = spv if spv is not None else _ZERO
            if c.latency_compensation and sp_age > 0.0 and spv is not None:
                target = tuple(a + v * sp_age for a, v in zip(sp, spv, strict=True))
            acc = spa if spa is not None else self._estimated_acceleration(sp_stamp, vel)
            holding = False
            if (
                c.align_setpoint
                and not c.latency_compensation
                and fresh
                and sp_stamp is not None
                and stamp is not None
            ):
                lim = c.setpoint_max_age
                shift = max(-lim, min(lim, stamp - sp_stamp))
        else:
            target, vel, acc, holding = self._hold, _ZERO, _ZERO, True
            self._sp_prev, self._sp_acc = None, _ZERO
        # max() of the list, then its first index: the same k as max(range, key=...)
        jump = [abs(a - b) for a, b in zip(target, self._hold, strict=True)]
        if max(jump) > c.max_setpoint_step:
            k = jump.index(max(jump))
            self._fault(
                FaultCause.SETPOINT_JUMP,
                f"setpoint of axis {k} jumped {jump[k]:.4f} rad in one cycle "
                f"(limit {c.max_setpoint_step:g} rad)",
            )
            return self._zero(target)
        self._hold = target
        aligned = target
        if shift != 0.0:
            half = 0.5 * shift * shift
            aligned = tuple(
                [p + v * shift + a * half for p, v, a in zip(target, vel, acc, strict=True)]
            )
        err = tuple([a - b for a, b in zip(aligned, q, strict=True)])
        abs_err = [abs(x) for x in err]
        if max(abs_err) > c.max_following_error:
            k = abs_err.index(max(abs_err))
            self._fault(
                FaultCause.FOLLOWING_ERROR,
                f"following error of axis {k} is {err[k]:+.4f} rad "
                f"(limit {c.max_following_error:g} rad)",
            )
            return self._zero(target)
        loops = self.loops
        if sp_efforts is None:
            ffe = _ZERO
        else:  # torque feedforward; the inertia ka holds comes out of the acceleration term
            spe = _vec("setpoints.efforts", sp_efforts)
            if not _finite(spe):
                self._fault(FaultCause.NONFINITE, "NaN or inf in the setpoints' efforts")
                return self._zero(None)
            assert spe is not None
            ffe = tuple(
                [e - loop.gains.ff_inertia * a for e, loop, a in zip(spe, loops, acc, strict=True)]
            )
        efforts = tuple(
            [
                loop.update(aligned[i], vel[i], acc[i], q[i], qd[i], dt, ffe[i])
                for i, loop in enumerate(loops)
            ]
        )
        return Commands(
            efforts,
            self.state,
            err,
            target,
            holding,
            tuple([loop.limited for loop in loops]),
            self.reason,
        )

    # ------------------------------------------------------------------ internals
    def _estimated_acceleration(
        self, stamp: float | None, vel: tuple[float, ...]
    ) -> tuple[float, ...]:
        """Setpoint acceleration from the change of velocity since the previous setpoint (by
        their stamps), held while the same setpoint repeats; zero without stamps, after a gap
        longer than setpoint_max_age, or when the option is off."""
        c = self.config
        if not c.setpoint_acceleration_from_velocity or stamp is None:
            return _ZERO
        prev = self._sp_prev
        if prev is not None:
            gap = stamp - prev[0]
            if gap == 0.0:
                return self._sp_acc
            if 0.0 < gap <= c.setpoint_max_age:
                self._sp_acc = tuple((v - w) / gap for v, w in zip(vel, prev[1], strict=True))
            else:
                self._sp_acc = _ZERO
        else:
            self._sp_acc = _ZERO
        self._sp_prev = (stamp, vel)
        return self._sp_acc

    def _zero(self, target: tuple[float, ...] | None) -> Commands:
        for loop in self.loops:
            loop.reset()
        q = self._last_q
        if q is None:
            err, active = _ZERO, _ZERO
        elif target is None:
            err, active = _ZERO, q
        else:
            err, active = tuple(a - b for a, b in zip(target, q, strict=True)), target
        if self.state != ControllerState.ENABLED:
            self._hold = None
        return Commands(
            _ZERO, self.state, err, active, target is None, (False,) * NUM_AXES, self.reason
        )

    def _fault(self, cause: FaultCause, reason: str) -> None:
        self.causes |= cause
        if self.state not in (ControllerState.FAULT, ControllerState.ESTOP):
            self._go(ControllerState.FAULT, reason)

    def _go(self, target: ControllerState, reason: str) -> None:
        self.transitions.append(Transition(self.time, self.state, target, reason))
        self.state = target
        self.reason = reason
        if target != ControllerState.ENABLED:
            self._hold = None
            self._sp_prev, self._sp_acc = None, _ZERO
            for loop in self.loops:
                loop.reset()

    @staticmethod
    def _describe(causes: FaultCause) -> str:
        names = {
            FaultCause.FEEDBACK_STALE: "stale or missing feedback",
            FaultCause.NONFINITE: "NaN/inf in the inputs",
            FaultCause.FOLLOWING_ERROR: "following error",
            FaultCause.SETPOINT_JUMP: "setpoint jump",
        }
        return ", ".join(text for flag, text in names.items() if flag & causes) or "none"

    def diagnostics(self) -> dict[str, object]:
        """Key values for /diagnostics."""
        return {
            "state": self.state.value,
            "reason": self.reason,
            "fault_causes": self._describe(self.causes),
            "present_causes": self._describe(self.present),
            "stale_cycles": self._stale,
            "cycles": self.cycles,
            "transitions": len(self.transitions),
        }
