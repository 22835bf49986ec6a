"""Effort feedforward benchmark: ``python -m bench.effort_feedforward`` (also in ``make bench``).

The demo's motions (circle, tilt, yaw) at the rated payload, on the simulated target with the
mechanism in its plant, in lockstep (simulated time: the figures do not depend on the machine),
twice: with the controller's effort feedforward (the setpoints' efforts from the inverse
dynamics, ``effort_feedforward: true``) and without (PID + kv·v + ka·a only). Prints the RMS and
the peak following error of each drive both ways and their ratios. Goal (issue "Mechanism
dynamics"): at least 5x lower RMS and 3x lower peak with it, on the worst drive.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import machine, write_json
from hexa_bringup.lockstep import GOLDEN_IK_OVERRIDES, LockstepRig, demo_limits
from hexa_bringup.scenario import demo_scenario
from hexa_controller.config import ControllerConfig
from hexa_hil_bridge.mechanism_config import MechanismConfig
from hexa_hil_bridge.target_config import TargetConfig
from hexa_kinematics import JOINT_NAMES
from hexa_kinematics.dynamics import DynamicsModel, Payload

PHASES = ("circle", "tilt", "yaw")
GOAL_RMS_RATIO = 5.0
GOAL_PEAK_RATIO = 3.0
RATED_PAYLOAD_KG = 3.0  #: the demo's payload
PAYLOAD_COM = (0.0, 0.0, 0.05)


def following_errors(feedforward: bool, payload_kg: float) -> np.ndarray:
    """|setpoint - position| of every cycle of the phases (cycles x 6), rad."""
    target = TargetConfig(
        mechanism=MechanismConfig(enabled=True, payload_mass=payload_kg, payload_com=PAYLOAD_COM)
    )
    model = DynamicsModel.default().with_payload(Payload.point(payload_kg, PAYLOAD_COM))
    rig = LockstepRig(
        limits=demo_limits(GOLDEN_IK_OVERRIDES),
        target=target,
        controller=ControllerConfig(effort_feedforward=feedforward),
        dynamics=model if feedforward else None,
    )
    steps = {s.phase: s for s in demo_scenario()}
    try:
        rig.enable()
        rig.run_step(steps["home"])
        assert rig.log is not None
        start = len(rig.log.t)
        for name in PHASES:
            rig.run_step(steps[name])
        if rig.ctrl.state.name != "ENABLED":
            raise RuntimeError(f"controller left ENABLED: {rig.ctrl.reason}")
        err = np.asarray(rig.log.setpoints[start:]) - np.asarray(rig.log.positions[start:])
    finally:
        rig.close()
    return np.abs(err)


def run(payload_kg: float) -> dict[str, Any]:
    out: dict[str, Any] = {"machine": machine(), "payload_kg": payload_kg, "phases": PHASES}
    for name, ff in (("with", True), ("without", False)):
        e = following_errors(ff, payload_kg)
        out[name] = {
            "rms_mrad": (np.sqrt((e**2).mean(axis=0)) * 1e3).tolist(),
            "peak_mrad": (e.max(axis=0) * 1e3).tolist(),
            "cycles": int(e.shape[0]),
        }
    w, wo = out["with"], out["without"]
    out["rms_ratio"] = max(wo["rms_mrad"]) / max(w["rms_mrad"])
    out["peak_ratio"] = max(wo["peak_mrad"]) / max(w["peak_mrad"])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--payload-kg", type=float, default=RATED_PAYLOAD_KG)
    ap.add_argument("--no-fail", action="store_true", help="exit 0 even if a goal is missed")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    args = ap.parse_args(argv)
    print(f"effort feedforward benchmark on {machine()} (lockstep: simulated time)", flush=True)
    r = run(args.payload_kg)
    print(f"{'+'.join(PHASES)} at {r['payload_kg']:g} kg (centre of mass {PAYLOAD_COM} m), "
          f"{r['with']['cycles']} cycles; following error [mrad]")
    print(f"{'drive':9s} {'RMS with':>9s} {'without':>9s} {'peak with':>10s} {'without':>9s}")
    for k, name in enumerate(JOINT_NAMES):
        print(f"{name:9s} {r['with']['rms_mrad'][k]:9.4f} {r['without']['rms_mrad'][k]:9.4f} "
              f"{r['with']['peak_mrad'][k]:10.4f} {r['without']['peak_mrad'][k]:9.4f}")
    ok_rms = r["rms_ratio"] >= GOAL_RMS_RATIO
    ok_peak = r["peak_ratio"] >= GOAL_PEAK_RATIO
    print(f"worst drive RMS  {r['rms_ratio']:6.1f}x lower with it  goal >= {GOAL_RMS_RATIO:g}x  "
          f"{'PASS' if ok_rms else 'FAIL'}")
    print(f"worst drive peak {r['peak_ratio']:6.1f}x lower with it  goal >= {GOAL_PEAK_RATIO:g}x  "
          f"{'PASS' if ok_peak else 'FAIL'}")
    if args.json:
        write_json(args.json, r)
    return 0 if (ok_rms and ok_peak) or args.no_fail else 1


if __name__ == "__main__":
    sys.exit(main())
