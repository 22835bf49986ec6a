"""A lost drive on the mechanism (lockstep, simulated time): the platform sags on that side and
the controller faults on the following error, as it should (docs/dynamics.md, "The plant")."""

from __future__ import annotations

import numpy as np

from hexa_bringup.lockstep import LockstepRig, demo_limits, demo_rig_setup
from hexa_controller.supervisor import ControllerState
from hexa_kinematics import forward


def test_a_dead_drive_sags_and_faults_on_following_error() -> None:
    target, dynamics = demo_rig_setup()
    rig = LockstepRig(limits=demo_limits(), target=target, dynamics=dynamics)
    try:
        rig.enable()
        rig.run_for(0.3)
        assert rig.state is not None
        g = rig.geometry
        z0 = forward(g, rig.state.positions).position[2]
        held = np.asarray(rig.state.positions)
        rig.sim.set_faults(dead_axis=0)
        sagged = None
        for _ in range(int(3.0 * rig.rate)):
            rig.step()
            if sagged is None and abs(rig.state.positions[0] - held[0]) > 0.02:
                sagged = forward(g, rig.state.positions).position[2]
            if rig.ctrl.state == ControllerState.FAULT:
                break
        assert rig.ctrl.state == ControllerState.FAULT, rig.ctrl.reason
        assert "following error of axis 0" in rig.ctrl.reason
        assert sagged is not None and sagged < z0 - 1e-4  # the platform went down with it
    finally:
        rig.close()


def test_the_same_hold_without_the_fault_stays_enabled() -> None:
    target, dynamics = demo_rig_setup()
    rig = LockstepRig(limits=demo_limits(), target=target, dynamics=dynamics)
    try:
        rig.enable()
        rig.run_for(2.0)
        assert rig.ctrl.state == ControllerState.ENABLED
        assert rig.state is not None
        err = np.asarray(rig.goals.angles) - np.asarray(rig.state.positions)
        assert np.abs(err).max() < 1e-3
    finally:
        rig.close()
