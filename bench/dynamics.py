"""Dynamics benchmark: ``python -m bench.dynamics`` (also in ``make bench``).

Prints, for the default geometry and inertia with a 3 kg payload, each figure with its goal and
the batch IK rate measured in the same run (the ratio carries across machines):

- ``inverse_dynamics_batch`` evaluations/s on 200,000 random motion points (pose, twist,
  acceleration), IK included; goal >= 1,000,000/s;
- ``inverse_dynamics`` microseconds per call (compiled, and the pure-Python reference), IK
  check included; goal <= 50 us;
- ``inverse_batch`` poses/s on the same poses (the reference figure);
- the torque check of 10,000 trajectory samples (``check_motion``: IK, the motion's and the
  gravity part's torques, peak/RMS/hold rules); goal <= 100 ms; reference: ``inverse_batch`` of
  the same 10,000 poses;
- the payload capacity of 1,000,000 poses (``payload_capacity``: IK and two batch inverse
  dynamics); goal <= 10 s; reference: ``inverse_batch`` of the same poses (``--quick``: 200,000
  poses, the time scaled to 1,000,000).

Timings are the best of several repeats. Exit status 0 when every goal is met (``--no-fail``:
always 0).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from bench.common import best_of, machine, write_json
from hexa_kinematics import Pose, inverse_batch
from hexa_kinematics.dynamics import (
    DynamicsModel,
    Payload,
    compiled,
    inverse_dynamics,
    inverse_dynamics_batch,
    inverse_dynamics_py,
)
from hexa_kinematics.dynamics.capacity import payload_capacity
from hexa_kinematics.dynamics.feasibility import check_motion

GOAL_BATCH_PER_S = 1_000_000
GOAL_SCALAR_US = 50.0
GOAL_CHECK_10K_S = 0.100
GOAL_CAPACITY_1M_S = 10.0


def motion_points(model: DynamicsModel, n: int, seed: int = 0) -> tuple[np.ndarray, ...]:
    """``n`` reachable random (positions, quaternions, twists, accels) over the workspace."""
    rng = np.random.default_rng(seed)
    out: list[list[np.ndarray]] = [[], [], [], []]
    count = 0
    while count < n:
        m = 2 * n
        P = np.column_stack([rng.uniform(-0.04, 0.04, (m, 2)), rng.uniform(0.17, 0.26, m)])
        eul = np.column_stack([rng.uniform(-0.2, 0.2, (m, 2)), rng.uniform(-np.pi, np.pi, m)])
        Q = Rotation.from_euler("xyz", eul).as_quat()
        _, ok = inverse_batch(model.geometry, P, Q)
        T = rng.normal(0.0, [0.1, 0.1, 0.1, 1.0, 1.0, 1.0], (m, 6))
        A = rng.normal(0.0, [1.0, 1.0, 1.0, 10.0, 10.0, 10.0], (m, 6))
        for dst, src in zip(out, (P, Q, T, A), strict=True):
            dst.append(src[ok])
        count += int(ok.sum())
    P, Q, T, A = (np.concatenate(x)[:n] for x in out)
    return P, Q, T, A


def run(quick: bool = False) -> dict[str, Any]:
    model = DynamicsModel.default().with_payload(Payload.point(3.0, (0.0, 0.0, 0.05)))
    repeat = 3 if quick else 7
    n = 20_000 if quick else 200_000
    P, Q, T, A = motion_points(model, n)
    t_ik = best_of(lambda: inverse_batch(model.geometry, P, Q), repeat)
    t_id = best_of(lambda: inverse_dynamics_batch(model, P, Q, T, A), repeat)
    poses = [Pose(P[i], Q[i]) for i in range(1000)]
    pts = list(zip(poses, T[:1000].tolist(), A[:1000].tolist(), strict=True))

    def scalar() -> None:
        for pose, tw, ac in pts:
            inverse_dynamics(model, pose, tw, ac)

    def scalar_py() -> None:
        for pose, tw, ac in pts:
            inverse_dynamics_py(model, pose, tw, ac)

    t_s = best_of(scalar, repeat) / len(pts)
    t_py = best_of(scalar_py, max(1, repeat // 2)) / len(pts)
    return {
        "machine": machine(),
        "compiled": compiled.COMPILED,
        "points": n,
        "inverse_batch_per_s": n / t_ik,
        "inverse_dynamics_batch_per_s": n / t_id,
        "batch_dynamics_vs_ik": t_ik / t_id,
        "inverse_dynamics_us": t_s * 1e6,
        "inverse_dynamics_py_us": t_py * 1e6,
    }


def run_plans(quick: bool = False) -> dict[str, Any]:
    """The torque check of 10,000 samples and the capacity of 1,000,000 poses."""
    model = DynamicsModel.default().with_payload(Payload.point(3.0, (0.0, 0.0, 0.05)))
    repeat = 3 if quick else 7
    n_cap = 200_000 if quick else 1_000_000
    P, Q, T, A = motion_points(model, n_cap, seed=1)
    n = 10_000
    t_ik10 = best_of(lambda: inverse_batch(model.geometry, P[:n], Q[:n]), repeat)
    t_check = best_of(lambda: check_motion(model, P[:n], Q[:n], T[:n], A[:n], 0.002), repeat)
    t_ik = best_of(lambda: inverse_batch(model.geometry, P, Q), max(1, repeat // 2))
    t_cap = best_of(lambda: payload_capacity(model, P, Q, (0.0, 0.0, 0.05), mass=3.0),
                    max(1, repeat // 2))
    scale = 1_000_000 / n_cap
    return {
        "check_samples": n,
        "check_10k_s": t_check,
        "inverse_batch_10k_s": t_ik10,
        "capacity_poses": n_cap,
        "capacity_1m_s": t_cap * scale,
        "inverse_batch_1m_s": t_ik * scale,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer points and repeats")
    ap.add_argument("--no-fail", action="store_true", help="exit 0 even if a goal is missed")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    args = ap.parse_args(argv)
    print(f"dynamics benchmark on {machine()}", flush=True)
    r = run(args.quick)
    ok_batch = r["inverse_dynamics_batch_per_s"] >= GOAL_BATCH_PER_S
    ok_scalar = r["inverse_dynamics_us"] <= GOAL_SCALAR_US
    print(f"compiled path: {r['compiled']}; {r['points']} motion points (3 kg payload)")
    print(f"inverse_batch (IK, reference)  {r['inverse_batch_per_s'] / 1e6:8.2f} M poses/s")
    print(f"inverse_dynamics_batch         {r['inverse_dynamics_batch_per_s'] / 1e6:8.2f} M/s  "
          f"goal >= {GOAL_BATCH_PER_S / 1e6:.1f} M/s  {'PASS' if ok_batch else 'FAIL'}  "
          f"({r['batch_dynamics_vs_ik']:.3f} x the IK rate)")
    print(f"inverse_dynamics (one point)   {r['inverse_dynamics_us']:8.2f} us   goal <= "
          f"{GOAL_SCALAR_US:.0f} us  {'PASS' if ok_scalar else 'FAIL'}  "
          f"(pure-Python reference {r['inverse_dynamics_py_us']:.1f} us)")
    p = run_plans(args.quick)
    r.update(p)
    ok_check = p["check_10k_s"] <= GOAL_CHECK_10K_S
    ok_cap = p["capacity_1m_s"] <= GOAL_CAPACITY_1M_S
    print(f"torque check, 10,000 samples   {p['check_10k_s'] * 1e3:8.2f} ms   goal <= "
          f"{GOAL_CHECK_10K_S * 1e3:.0f} ms  {'PASS' if ok_check else 'FAIL'}  "
          f"(inverse_batch of the same poses {p['inverse_batch_10k_s'] * 1e3:.2f} ms)")
    scaled = "" if p["capacity_poses"] == 1_000_000 else f", scaled from {p['capacity_poses']:,}"
    print(f"payload capacity, 1,000,000    {p['capacity_1m_s']:8.2f} s    goal <= "
          f"{GOAL_CAPACITY_1M_S:.0f} s   {'PASS' if ok_cap else 'FAIL'}  "
          f"(inverse_batch of the same poses {p['inverse_batch_1m_s']:.2f} s{scaled})")
    if args.json:
        write_json(args.json, r)
    ok = ok_batch and ok_scalar and ok_check and ok_cap
    return 0 if ok or args.no_fail else 1


if __name__ == "__main__":
    sys.exit(main())
