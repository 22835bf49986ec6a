"""``python -m hexa_kinematics.dynamics``: the drive torques of one motion point, as JSON.

Example (3 kg, 5 cm above the platform, at home, accelerating up at 2 m/s²)::

    python -m hexa_kinematics.dynamics --pose 0 0 0.216 --payload-kg 3 --payload-com 0 0 0.05 \\
        --accel 0 0 2 0 0 0

Prints the pose, the drive angles, the torques (total, and the static gravity part) per drive,
the limits and the worst drive's share of each. ``--mjcf FILE`` also writes the MuJoCo model of
the mechanism (docs/dynamics.md). Exit status 0; 2 for bad input or an unreachable pose, with
the reason on stderr.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from hexa_runtime.joints import JOINT_NAMES

from ..errors import KinematicsError
from ..geometry import Geometry, default_geometry_path
from ..inverse import inverse
from ..pose import Pose
from .model import DynamicsModel, Inertia, Payload, default_inertia_path
from .virtual_work import gravity_torques, inverse_dynamics


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m hexa_kinematics.dynamics",
        description="Drive torques [N·m, drive side] of the hexa mechanism for one platform "
        "pose, twist and acceleration (inverse dynamics of the closed chain), as JSON.",
    )
    p.add_argument("--pose", type=float, nargs="+", metavar="V", required=True,
                   help="x y z [m] [roll pitch yaw [deg]] of hexa_platform in hexa_base")
    p.add_argument("--twist", type=float, nargs=6, metavar="V", default=None,
                   help="vx vy vz [m/s] wx wy wz [rad/s] of the platform origin, in hexa_base")
    p.add_argument("--accel", type=float, nargs=6, metavar="V", default=None,
                   help="ax ay az [m/s²] alx aly alz [rad/s²], in hexa_base")
    p.add_argument("--payload-kg", type=float, default=None,
                   help="payload mass [kg] (replaces the inertia file's payload; a point mass)")
    p.add_argument("--payload-com", type=float, nargs=3, metavar="V", default=(0.0, 0.0, 0.0),
                   help="payload centre of mass [m] in hexa_platform (default 0 0 0)")
    p.add_argument("--geometry", type=Path, default=None,
                   help=f"geometry YAML (default {default_geometry_path()})")
    p.add_argument("--inertia", type=Path, default=None,
                   help=f"inertia YAML (default {default_inertia_path()})")
    p.add_argument("--mjcf", type=Path, default=None,
                   help="also write the MuJoCo model (MJCF) of the mechanism to this file")
    return p


def report(
    model: DynamicsModel, pose: Pose, twist: Any = None, accel: Any = None
) -> dict[str, Any]:
    """What the CLI prints, as a dict (also for tests and other tools)."""
    q = inverse(model.geometry, pose)
    tau = inverse_dynamics(model, pose, twist, accel, angles=q)
    grav = gravity_torques(model, pose, angles=q)
    drive = model.inertia.drive
    worst = max(range(6), key=lambda k: abs(tau[k]))
    pay = model.inertia.payload
    return {
        "pose": {"position_m": list(pose.position),
                 "rpy_deg": [math.degrees(a) for a in pose.rpy()],
                 "quaternion_xyzw": list(pose.quaternion)},
        "twist": list(twist) if twist is not None else [0.0] * 6,
        "accel": list(accel) if accel is not None else [0.0] * 6,
        "payload": {"mass_kg": pay.mass, "com_m": list(pay.com)},
        "drive_angles_deg": {n: math.degrees(v) for n, v in zip(JOINT_NAMES, q, strict=True)},
        "torque_nm": dict(zip(JOINT_NAMES, tau, strict=True)),
        "gravity_torque_nm": dict(zip(JOINT_NAMES, grav, strict=True)),
        "limits_nm": {"continuous": drive.torque_limit_continuous,
                      "peak": drive.torque_limit_peak},
        "worst_drive": JOINT_NAMES[worst],
        "worst_share_of_continuous": abs(tau[worst]) / drive.torque_limit_continuous,
        "worst_share_of_peak": abs(tau[worst]) / drive.torque_limit_peak,
    }


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if len(args.pose) not in (3, 6):
            raise ValueError(f"--pose takes x y z or x y z roll pitch yaw, got {len(args.pose)} "
                             "numbers")
        x, y, z, *rpy = args.pose
        roll, pitch, yaw = (math.radians(a) for a in rpy) if rpy else (0.0, 0.0, 0.0)
        pose = Pose.from_rpy(x, y, z, roll, pitch, yaw)
        geometry = Geometry.from_yaml(args.geometry) if args.geometry else Geometry.default()
        inertia = Inertia.from_yaml(args.inertia or default_inertia_path())
        if args.payload_kg is not None:
            inertia = inertia.with_payload(Payload.point(args.payload_kg, args.payload_com))
        model = DynamicsModel(geometry, inertia)
        out = report(model, pose, args.twist, args.accel)
        if args.mjcf is not None:
            from .mjcf import mjcf_from_model

            args.mjcf.write_text(mjcf_from_model(model), encoding="utf-8")
            out["mjcf"] = str(args.mjcf)
    except (KinematicsError, ValueError, OSError) as exc:
        print(f"hexa_kinematics.dynamics: {exc}", file=sys.stderr)
        return 2
    json.dump(out, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
