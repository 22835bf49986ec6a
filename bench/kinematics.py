"""Kinematics benchmark: ``make bench`` (or ``python -m bench.kinematics``).

Prints, for the default geometry, each figure with its goal and a reference measured in the same
run (ratios, not absolute numbers, are what carries across machines):

- ``inverse_batch`` poses/s on 100,000 poses (1,000 distinct, repeated), against per-pose Python
  loops over :func:`inverse_py` (the goal's reference) and over the compiled :func:`inverse`;
- ``inverse`` microseconds per call (the compiled fast path when built, and the pure-Python
  reference ``inverse_py`` beside it);
- ``forward`` warm-started microseconds per call, against ``scipy.optimize.fsolve`` on the same
  three equations from the same start;
- ``forward`` precision: the worst pose error of IK then FK on 1,000 random reachable poses,
  seeded with the pose itself and with the pose moved by ~1e-3;
- ``forward_all`` milliseconds per configuration.

Timings are the best of several repeats (the least disturbed by other load on a shared machine).
Exit status is 0 when every goal is met, 1 otherwise (``--no-fail`` always exits 0).
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import best_of, machine, write_json
from hexa_kinematics.forward import (
    _pairs,
    _phis_from_pose,
    _vertices,
    forward,
    forward_all,
    forward_py,
    pose_from_vertices,
)
from hexa_kinematics.geometry import Geometry
from hexa_kinematics.inverse import COMPILED, inverse, inverse_batch, inverse_py
from hexa_kinematics.pose import Pose, quaternion_from_rpy

_best = best_of


def _workspace_poses(g: Geometry, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    P_all, Q_all = [], []
    count = 0
    while count < n:
        m = 4 * n
        P = np.column_stack(
            [rng.uniform(-0.04, 0.04, m), rng.uniform(-0.04, 0.04, m), rng.uniform(0.17, 0.26, m)]
        )
        rpy = np.column_stack(
            [rng.uniform(-0.2, 0.2, m), rng.uniform(-0.2, 0.2, m), rng.uniform(-np.pi, np.pi, m)]
        )
        Q = np.array([quaternion_from_rpy(*r) for r in rpy])
        _, ok = inverse_batch(g, P, Q)
        P_all.append(P[ok])
        Q_all.append(Q[ok])
        count += int(ok.sum())
    return np.concatenate(P_all)[:n], np.concatenate(Q_all)[:n]


def _circle_path(g: Geometry, n: int, rate_hz: float = 500.0) -> list[Pose]:
    """A 2 cm circle at 0.5 Hz with a 5 degree tilt, sampled at the control rate."""
    t = np.arange(n) / rate_hz
    w = 2 * np.pi * 0.5
    return [
        Pose.from_rpy(
            0.02 * math.cos(w * s),
            0.02 * math.sin(w * s),
            g.home_height,
            math.radians(5) * math.sin(w * s),
            math.radians(5) * math.cos(w * s),
            0.0,
        )
        for s in t
    ]


def run(quick: bool = False) -> dict[str, Any]:
    g = Geometry.default()
    repeat = 3 if quick else 7
    results: dict[str, Any] = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
        "quick": quick,
    }

    # inverse_batch vs Python loops over inverse_py() and inverse()
    n_batch = 20_000 if quick else 100_000
    P, Q = _workspace_poses(g, 1000)
    reps = n_batch // len(P)
    Pb, Qb = np.tile(P, (reps, 1)), np.tile(Q, (reps, 1))
    t_batch = _best(lambda: inverse_batch(g, Pb, Qb), repeat)
    poses = [Pose(tuple(p), tuple(q)) for p, q in zip(P, Q, strict=True)]

    def loop() -> None:
        for pose in poses:
            inverse(g, pose)

    def loop_py() -> None:
        for pose in poses:
            inverse_py(g, pose)

    t_loop = _best(loop, repeat)
    t_loop_py = _best(loop_py, repeat)
    batch_rate = len(Pb) / t_batch
    loop_rate = len(poses) / t_loop_py
    results["compiled_fast_path"] = COMPILED
    results["inverse_batch_poses_per_s"] = batch_rate
    results["inverse_loop_poses_per_s"] = loop_rate
    results["inverse_batch_vs_loop"] = batch_rate / loop_rate
    results["inverse_batch_vs_compiled_loop"] = batch_rate * t_loop / len(poses)
    results["inverse_us"] = t_loop / len(poses) * 1e6
    results["inverse_py_us"] = t_loop_py / len(poses) * 1e6

    # forward, warm-started from the previous sample of a 500 Hz trajectory, vs fsolve
    path = _circle_path(g, 500 if quick else 2000)
    angles = []
    ref = None
    for pose in path:
        ref = inverse(g, pose, ref)
        angles.append(ref)
    seeds = [path[0], *path[:-1]]
    work = list(zip(angles, seeds, strict=True))

    def fwd() -> None:
        for q, s in work:
            forward(g, q, s)

    def fwd_py() -> None:
        for q, s in work:
            forward_py(g, q, s)

    t_fwd = _best(fwd, repeat) / len(work)
    t_fwd_py = _best(fwd_py, repeat) / len(work)
    results["forward_py_us"] = t_fwd_py * 1e6
    for (q, _s), truth in zip(work, path, strict=True):  # sanity: the benchmark computes the truth
        for fk in (forward, forward_py):
            dt, dr = fk(g, q, _s).distance(truth)
            assert dt < 1e-9 and dr < 1e-9

    from scipy.optimize import fsolve

    a2 = g.platform_side**2

    zhat = np.array([0.0, 0.0, 1.0])
    side_i, side_j = np.array([0, 1, 2]), np.array([1, 2, 0])

    def fsolve_numpy(q: tuple[float, ...], seed: Pose) -> Pose:
        """The usual way to write it: numpy vectors for N_i, e_i, C_i; fsolve's own Jacobian."""
        pairs = np.array(_pairs(g, q))
        N = np.column_stack([pairs[:, 0], pairs[:, 1], np.zeros(3)])
        e = np.column_stack([pairs[:, 2], pairs[:, 3], np.zeros(3)])
        r = pairs[:, 4:5]

        def F(phi: np.ndarray) -> np.ndarray:
            C = N + r * (np.cos(phi)[:, None] * e + np.sin(phi)[:, None] * zhat)
            d = C[side_i] - C[side_j]
            return np.einsum("ij,ij->i", d, d) - a2

        phi = fsolve(F, _phis_from_pose(_pairs(g, q), g, seed), xtol=1e-12)
        C = N + r * (np.cos(phi)[:, None] * e + np.sin(phi)[:, None] * zhat)
        return pose_from_vertices(*C.tolist())

    def fsolve_python(q: tuple[float, ...], seed: Pose) -> Pose:
        """The strongest reference: fsolve on this module's own pure-Python residual."""
        pairs = _pairs(g, q)

        def F(phi: np.ndarray) -> list[float]:
            c = _vertices(pairs, phi.tolist())
            return [
                sum((c[i][k] - c[j][k]) ** 2 for k in range(3)) - a2
                for i, j in ((0, 1), (1, 2), (2, 0))
            ]

        phi = fsolve(F, _phis_from_pose(pairs, g, seed), xtol=1e-12)
        return pose_from_vertices(*_vertices(pairs, phi.tolist()))

    sub = work[:: 4 if quick else 2]
    for (q, s), truth in zip(sub[:20], path[:: 4 if quick else 2], strict=False):
        for solver in (fsolve_numpy, fsolve_python):  # the references must be right too
            dt, dr = solver(q, s).distance(truth)
            assert dt < 1e-9 and dr < 1e-9, solver.__name__

    t_np = _best(lambda: [fsolve_numpy(q, s) for q, s in sub], max(1, repeat // 2)) / len(sub)
    t_py = _best(lambda: [fsolve_python(q, s) for q, s in sub], max(1, repeat // 2)) / len(sub)
    results["forward_us"] = t_fwd * 1e6
    results["forward_fsolve_numpy_us"] = t_np * 1e6
    results["forward_fsolve_python_us"] = t_py * 1e6
    results["forward_vs_fsolve_numpy"] = t_np / t_fwd
    results["forward_vs_fsolve_python"] = t_py / t_fwd
    results["forward_py_vs_fsolve_numpy"] = t_np / t_fwd_py
    results["forward_py_vs_fsolve_python"] = t_py / t_fwd_py

    # forward precision: IK angles of random reachable poses back through FK
    rng = np.random.default_rng(9)
    worst_m = worst_rad = 0.0
    for p, q in zip(P, Q, strict=True):
        pose = Pose(tuple(p), tuple(q))
        angles_k = inverse(g, pose)
        moved_q = q + rng.normal(0.0, 1e-3, 4)
        moved = Pose(tuple(p + rng.normal(0.0, 1e-3, 3)), tuple(moved_q / np.linalg.norm(moved_q)))
        for seed in (pose, moved):
            for fk in (forward, forward_py):
                dt, dr = fk(g, angles_k, seed).distance(pose)
                worst_m, worst_rad = max(worst_m, dt), max(worst_rad, dr)
    results["forward_roundtrip_m"] = worst_m
    results["forward_roundtrip_rad"] = worst_rad

    # forward_all
    cfg = [tuple(inverse(g, Pose(tuple(p), tuple(q)))) for p, q in zip(P[:50], Q[:50], strict=True)]
    if quick:
        cfg = cfg[:10]

    def fall() -> None:
        for q in cfg:
            forward_all(g, q)

    t_all = _best(fall, repeat) / len(cfg)
    results["forward_all_ms"] = t_all * 1e3
    results["forward_all_modes_mean"] = float(np.mean([len(forward_all(g, q)) for q in cfg]))
    return results


GOALS = [
    ("inverse_batch_poses_per_s", ">=", 3e6, "inverse_batch poses/s (one core)"),
    ("inverse_batch_vs_loop", ">=", 100.0, "inverse_batch vs a per-pose loop over inverse_py"),
    ("inverse_us", "<=", 5.0, "inverse us/call"),
    ("forward_us", "<=", 20.0, "forward warm-started us/call"),
    ("forward_roundtrip_m", "<=", 1e-9, "forward round trip, worst position error (m)"),
    ("forward_roundtrip_rad", "<=", 1e-9, "forward round trip, worst angle error (rad)"),
    ("forward_vs_fsolve_numpy", ">=", 20.0, "forward speed-up vs fsolve, numpy residual"),
    ("forward_vs_fsolve_python", ">=", 20.0, "forward speed-up vs fsolve, pure-Python residual"),
    ("forward_all_ms", "<=", 2.0, "forward_all ms/configuration"),
]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench.kinematics", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer samples (seconds, for smoke tests)")
    ap.add_argument("--json", type=Path, help="also write the results to this JSON file")
    ap.add_argument("--no-fail", action="store_true", help="exit 0 even if a goal is missed")
    args = ap.parse_args(argv)
    r = run(quick=args.quick)
    print(f"hexa_kinematics benchmark on {machine()}, numpy {r['numpy']}, default geometry")
    path = "compiled (_fastkin)" if r["compiled_fast_path"] else "pure Python (no _fastkin)"
    print(f"  single-pose fast path: {path}")
    print(
        f"  inverse_batch : {r['inverse_batch_poses_per_s'] / 1e6:8.2f} M poses/s   "
        f"({r['inverse_batch_vs_loop']:.0f}x a per-pose loop over inverse_py at "
        f"{r['inverse_loop_poses_per_s'] / 1e3:.0f} k poses/s; "
        f"{r['inverse_batch_vs_compiled_loop']:.0f}x one over the compiled inverse)"
    )
    print(
        f"  inverse       : {r['inverse_us']:8.2f} us/call   (pure Python {r['inverse_py_us']:.2f})"
    )
    print(
        f"  forward       : {r['forward_us']:8.2f} us/call   (pure Python "
        f"{r['forward_py_us']:.2f}), warm-started from the previous sample of a 500 Hz trajectory"
    )
    print(
        f"    vs fsolve   : {r['forward_vs_fsolve_numpy']:8.1f}x  numpy residual "
        f"({r['forward_fsolve_numpy_us']:.0f} us/call; pure Python forward "
        f"{r['forward_py_vs_fsolve_numpy']:.1f}x)"
    )
    print(
        f"    vs fsolve   : {r['forward_vs_fsolve_python']:8.1f}x  this module's pure-Python "
        f"residual ({r['forward_fsolve_python_us']:.0f} us/call; pure Python forward "
        f"{r['forward_py_vs_fsolve_python']:.1f}x)"
    )
    print(
        f"  forward trip  : {r['forward_roundtrip_m']:8.1e} m, {r['forward_roundtrip_rad']:.1e} rad"
        " worst, IK then FK of 1,000 random poses (seeded with the pose, and moved by 1e-3)"
    )
    print(
        f"  forward_all   : {r['forward_all_ms']:8.3f} ms/configuration "
        f"({r['forward_all_modes_mean']:.1f} modes above the base on average)"
    )
    ok_all = True
    print("goals:")
    for key, op, goal, label in GOALS:
        v = r[key]
        ok = v >= goal if op == ">=" else v <= goal
        ok_all &= ok
        print(f"  [{'PASS' if ok else 'MISS'}] {label}: {v:.4g} (goal {op} {goal:g})")
    r["goals_met"] = ok_all
    if args.json:
        write_json(args.json, r)
    return 0 if ok_all or args.no_fail else 1


if __name__ == "__main__":
    sys.exit(main())
