"""Closed loop in lockstep through the real protocol: Controller + BridgeCore + TargetSim.

BridgeCore (host side) and TargetSim (firmware + plant) talk on a python-can ``virtual`` bus; the
test steps both at 500 Hz (no wall clock, deterministic) with the Controller in between. One
cycle: the target runs its cycle (applies the commands it received, advances the plant, sends
feedback), the host decodes the feedback, the controller computes the efforts, the host sends
them. A command computed from the feedback of cycle k acts during cycle k+1 (the real loop's
transport delay). ``pytest -s`` prints the measured figures.
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Callable, Iterator

import can
import numpy as np
import pytest

import hexa_kinematics as hk
from hexa_controller.config import ControllerConfig
from hexa_controller.supervisor import (
    Commands,
    Controller,
    ControllerState,
    DriveStates,
    Setpoints,
)
from hexa_hil_bridge import protocol as p
from hexa_hil_bridge.bridge_core import BridgeCore, DriveState
from hexa_hil_bridge.target_sim import TargetConfig, TargetSim

DT = 0.002
S = ControllerState
_channels = itertools.count()


class Lockstep:
    """Target, bridge and controller stepped together; ``t`` is the simulated time (s)."""

    def __init__(self, config: ControllerConfig | None = None) -> None:
        ch = f"hexa_controller_lockstep_{os.getpid()}_{next(_channels)}"
        self.bus_host = can.Bus(interface="virtual", channel=ch)
        self.bus_target = can.Bus(interface="virtual", channel=ch)
        self.sim = TargetSim(self.bus_target, TargetConfig())
        self.core = BridgeCore()
        self.core.activate()
        self.ctrl = Controller(config)
        self.t = 0.0
        self.state: DriveState | None = None

    def close(self) -> None:
        self.bus_host.shutdown()
        self.bus_target.shutdown()

    def step(self, setpoints: Setpoints | None = None) -> Commands:
        self.sim.step()
        while (m := self.bus_host.recv(0.0)) is not None:
            s = self.core.on_frame(
                m.arbitration_id, bytes(m.data), self.t, is_error=m.is_error_frame
            )
            if s is not None:
                self.state = s
        st = self.state
        states = None if st is None else DriveStates(st.positions, st.velocities, self.t - st.stamp)
        cmd = self.ctrl.update(setpoints, states, DT)
        self.core.set_command(cmd.efforts, self.t)
        for arbitration_id, data in self.core.cycle(self.t):
            self.bus_host.send(
                can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)
            )
        self.t += DT
        return cmd

    def run_until(self, pred: Callable[[], bool], what: str, cycles: int = 1000) -> None:
        for _ in range(cycles):
            self.step()
            if pred():
                return
        raise AssertionError(f"timed out waiting for {what}")

    def enable(self) -> None:
        """Target: wait for IDLE, acknowledge REBOOTED, ENABLE; then enable the controller."""
        status = lambda: self.core.target_status  # noqa: E731
        self.run_until(lambda: status() is not None and status().state == p.State.IDLE, "IDLE")
        self.core.reset()
        self.run_until(lambda: status() is not None and not status().faults, "faults cleared")
        self.core.request_mode(p.Mode.ENABLE)
        self.run_until(lambda: self.sim.firmware.state == p.State.ENABLED, "target ENABLED")
        assert self.ctrl.enable()[0]
        self.run_until(lambda: self.ctrl.state == S.ENABLED, "controller ENABLED")

    @property
    def q(self) -> tuple[float, ...]:
        assert self.state is not None
        return self.state.positions


@pytest.fixture
def rig() -> Iterator[Lockstep]:
    r = Lockstep()
    try:
        r.enable()
        for _ in range(25):
            r.step()
        yield r
    finally:
        r.close()


# ---------------------------------------------------------------------- step response


def test_five_degree_step_on_each_axis(rig: Lockstep) -> None:
    step = math.radians(5.0)
    hold = list(rig.q)
    worst_ts = worst_ov = 0.0
    for axis in range(6):
        sign = 1.0 if axis % 2 == 0 else -1.0
        start = hold[axis]
        hold[axis] = start + sign * step
        target = Setpoints(tuple(hold))
        before = rig.q
        ys, others = [], 0.0
        for i in range(150):  # 300 ms
            cmd = rig.step(target)
            assert cmd.state == S.ENABLED, cmd.reason
            ys.append(((i + 1) * DT, sign * (rig.q[axis] - start)))
            others = max(others, max(abs(rig.q[k] - before[k]) for k in range(6) if k != axis))
        overshoot = max(y for _, y in ys) / step - 1.0
        settle = max((t for t, y in ys if abs(y - step) > 0.02 * step), default=0.0)
        print(
            f"\n5° step, axis {axis} ({hk.JOINT_NAMES[axis]}): settles to 2 % in "
            f"{settle * 1e3:.0f} ms, overshoot {max(overshoot, 0.0) * 100:.2f} %, "
            f"other axes moved {math.degrees(others) * 1e3:.2f} mdeg"
        )
        worst_ts, worst_ov = max(worst_ts, settle), max(worst_ov, overshoot)
        assert settle <= 0.100
        assert overshoot <= 0.05
    print(f"worst: settling {worst_ts * 1e3:.0f} ms, overshoot {max(worst_ov, 0) * 100:.2f} %")


# ---------------------------------------------------------------------- trajectory


def circle_trajectory(
    duration: float, radius: float = 0.02, freq: float = 0.5, tilt: float = math.radians(5.0)
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A circle of ``radius`` at ``freq`` around home, the platform tilted by ``tilt`` towards
    the circle's current direction; the amplitude fades in over the first period (smoothstep,
    so the path starts at rest at home). Returns (t, q, qdot, qddot) of the six drives."""
    g = hk.Geometry.default()
    z0 = g.home_pose().position[2]
    t = np.arange(int(round(duration / DT)) + 1) * DT
    s = np.clip(t * freq, 0.0, 1.0)
    env = s**3 * (10.0 - 15.0 * s + 6.0 * s * s)
    w = 2.0 * math.pi * freq
    pos = np.stack(
        [env * radius * np.cos(w * t), env * radius * np.sin(w * t), np.full_like(t, z0)], 1
    )
    roll, pitch = -env * tilt * np.sin(w * t), env * tilt * np.cos(w * t)
    quats = np.array([hk.quaternion_from_rpy(a, b, 0.0) for a, b in zip(roll, pitch, strict=True)])
    q, valid = hk.inverse_batch(g, pos, quats, continuous=True)
    assert valid.all()
    qd = np.gradient(q, DT, axis=0)
    qdd = np.gradient(qd, DT, axis=0)
    return t, q, qd, qdd


def test_circle_trajectory_rms_following_error() -> None:
    periods, freq = 3, 0.5
    t, q, qd, qdd = circle_trajectory(periods / freq, freq=freq)
    r = Lockstep()
    try:
        r.enable()
        # The loop holds home; the path starts at home (within the enable tolerance).
        assert max(abs(a - b) for a, b in zip(r.q, q[0], strict=True)) < 1e-3
        errors = []
        for k in range(len(t)):
            cmd = r.step(Setpoints(tuple(q[k]), tuple(qd[k]), tuple(qdd[k])))
            assert cmd.state == S.ENABLED, cmd.reason
            errors.append(cmd.following_error)
    finally:
        r.close()
    err = np.array(errors)[t >= 1.0 / freq]  # after the first period
    rms = np.sqrt((err**2).mean(axis=0))
    peak = np.abs(err).max(axis=0)
    print(
        f"\ncircle 2 cm at {freq} Hz, tilt 5°: drive range "
        f"±{np.abs(q - q[0]).max() * 1e3:.0f} mrad, "
        f"peak {np.abs(qd).max():.2f} rad/s, {np.abs(qdd).max():.2f} rad/s²"
    )
    print("RMS following error [mrad]:", " ".join(f"{x * 1e3:.3f}" for x in rms))
    print("max following error [mrad]:", " ".join(f"{x * 1e3:.3f}" for x in peak))
    assert rms.max() <= 0.5e-3


# ---------------------------------------------------------------------- faults


def assert_zero_now_and_at_the_target(r: Lockstep, cmd: Commands) -> None:
    assert cmd.efforts == (0.0,) * 6
    r.step()  # the target applies what the host sent in the fault cycle
    assert r.sim.firmware.output == [0.0] * 6


def test_stale_feedback_target_silent(rig: Lockstep) -> None:
    hold = Setpoints(rig.q)
    rig.sim.set_faults(silent=True)
    cfg = rig.ctrl.config
    allowed = math.ceil(cfg.feedback_max_age / DT) + cfg.feedback_stale_cycles + 1
    n = 0
    for n in range(1, allowed + 1):  # noqa: B007 (n is reported below)
        cmd = rig.step(hold)
        if cmd.state != S.ENABLED:
            break
    assert cmd.state == S.FAULT, cmd.reason
    assert "stale" in cmd.reason
    print(f"\ntarget silent: controller FAULT after {n} cycles: {cmd.reason}")
    assert cmd.efforts == (0.0,) * 6
    assert not rig.ctrl.reset()[0]  # feedback still missing
    rig.sim.set_faults(silent=False)
    for _ in range(3):
        rig.step(hold)
    assert rig.ctrl.reset()[0]


def test_following_error_with_a_stuck_axis(rig: Lockstep) -> None:
    q0 = np.array(rig.q)
    rig.sim.set_faults(stuck_axis=2)
    speed = 1.0  # rad/s on every axis
    for i in range(1, 400):
        target = q0 + speed * i * DT
        cmd = rig.step(Setpoints(tuple(target), (speed,) * 6))
        if cmd.state != S.ENABLED:
            break
    assert cmd.state == S.FAULT
    assert "following error of axis 2" in cmd.reason
    print(f"\nstuck axis: FAULT after {i * DT * 1e3:.0f} ms: {cmd.reason}")
    assert rig.sim.firmware.state == p.State.ENABLED  # the controller saw it first
    assert_zero_now_and_at_the_target(rig, cmd)
    assert rig.ctrl.state == S.FAULT


def test_nan_setpoint(rig: Lockstep) -> None:
    hold = list(rig.q)
    rig.step(Setpoints(tuple(hold)))
    hold[4] = math.nan
    cmd = rig.step(Setpoints(tuple(hold)))
    assert cmd.state == S.FAULT and "NaN" in cmd.reason
    assert_zero_now_and_at_the_target(rig, cmd)


def test_setpoint_jump(rig: Lockstep) -> None:
    hold = list(rig.q)
    rig.step(Setpoints(tuple(hold)))
    hold[0] += 1.5 * rig.ctrl.config.max_setpoint_step
    cmd = rig.step(Setpoints(tuple(hold)))
    assert cmd.state == S.FAULT and "jumped" in cmd.reason
    assert_zero_now_and_at_the_target(rig, cmd)


def test_estop(rig: Lockstep) -> None:
    q0 = np.array(rig.q)
    for i in range(1, 30):  # moving, with effort on every axis
        cmd = rig.step(Setpoints(tuple(q0 + 0.5 * i * DT), (0.5,) * 6))
    assert all(e != 0.0 for e in cmd.efforts)
    rig.ctrl.estop()
    cmd = rig.step(Setpoints(tuple(q0 + 0.5 * 30 * DT), (0.5,) * 6))
    assert cmd.state == S.ESTOP
    assert_zero_now_and_at_the_target(rig, cmd)
    for _ in range(50):
        assert rig.step(Setpoints(rig.q)).state == S.ESTOP
    assert rig.ctrl.reset()[0]
    assert rig.ctrl.state == S.DISABLED
