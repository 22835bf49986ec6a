"""``python -m hexa_kinematics.workspace`` (``make workspace``): the report and the figures."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from ..dynamics.model import DynamicsModel, Inertia, default_inertia_path
from ..geometry import Geometry, default_geometry_path
from .analysis import analyse
from .capacity import capacity_map, write_capacity
from .plots import write_plots


def summary(report: dict[str, Any]) -> str:
    """Short human-readable summary of a report."""
    r = report
    mm = 1e3
    bb = r["bounding_box_m"]
    lines = [
        f"geometry: R = {r['geometry']['ring_radius']} m, l = {r['geometry']['rod_length']} m, "
        f"a = {r['geometry']['platform_side']} m, gap {r['geometry']['min_carriage_gap_deg']:.4g}"
        f" deg, cone {r['geometry']['joint_cone_limit_deg']} deg",
        f"grid: {r['resolution_m'] * mm:g} mm, {r['grid_shape']} nodes; {r['box_check']}",
        f"level workspace: {r['volume_l']:.4f} L ({r['volume_m3']:.3e} m^3), home inside: "
        f"{r['home_inside']}",
        f"  z on axis {r['z_range_m'][0] * mm:.2f} .. {r['z_range_m'][1] * mm:.2f} mm "
        f"(home {r['home_height_m'] * mm:.2f} mm)",
        f"  through home: x {r['x_range_through_home_m'][0] * mm:.2f} .. "
        f"{r['x_range_through_home_m'][1] * mm:.2f} mm, y {r['y_range_through_home_m'][0] * mm:.2f}"
        f" .. {r['y_range_through_home_m'][1] * mm:.2f} mm",
        f"  bounding box: x {bb['x'][0] * mm:.0f}..{bb['x'][1] * mm:.0f}, y {bb['y'][0] * mm:.0f}.."
        f"{bb['y'][1] * mm:.0f}, z {bb['z'][0] * mm:.0f}..{bb['z'][1] * mm:.0f} mm",
        f"at home: max roll +{r['max_roll_positive_deg_at_home']:.2f}/-"
        f"{r['max_roll_negative_deg_at_home']:.2f} deg, pitch "
        f"+{r['max_pitch_positive_deg_at_home']:.2f}/-{r['max_pitch_negative_deg_at_home']:.2f}"
        f" deg, tilt in all {r['tilt_azimuths']} "
        f"directions {r['max_tilt_deg_at_home']:.2f} deg",
        f"condition number at home {r['condition_number_at_home']:.3f}; on the home section "
        f"median {r['condition_number_on_home_section']['median']:.2f}, "
        f"max {r['condition_number_on_home_section']['max']:.3g}",
        f"yaw at home: {r['yaw_feasible_samples_at_home']}/{r['yaw_samples_at_home']} feasible "
        f"(full turn: {r['yaw_full_turn_at_home']}); full-yaw area at home height "
        f"{r['full_yaw_area_at_home_height_m2'] * 1e4:.1f} cm^2 of "
        f"{r['section_area_at_home_height_m2'] * 1e4:.1f} cm^2",
        f"run time {r['run_time_s']:.1f} s",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """CLI: analyse the workspace, write ``workspace.json`` and the PNGs into ``--out``."""
    parser = argparse.ArgumentParser(
        prog="python -m hexa_kinematics.workspace",
        description="Workspace analysis of the hexa mechanism (JSON report and PNG figures).",
    )
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder (default out)")
    parser.add_argument(
        "--geometry",
        type=Path,
        default=None,
        help="geometry YAML (default: the package's config/geometry.yaml)",
    )
    parser.add_argument(
        "--resolution",
        type=float,
        default=None,
        help="voxel grid step in metres (default 0.002, or 0.006 with --quick)",
    )
    parser.add_argument("--quick", action="store_true", help="coarse, fast run (for tests)")
    parser.add_argument(
        "--inertia", type=Path, default=None,
        help="inertia YAML for the payload capacity map (default: the package's "
        "config/inertia.yaml)",
    )
    parser.add_argument(
        "--payload-com", type=float, nargs=3, default=(0.0, 0.0, 0.0), metavar=("X", "Y", "Z"),
        help="centre of mass of the capacity map's point payload, m in hexa_platform (default 0)",
    )
    parser.add_argument(
        "--payload-accel", type=float, nargs=6, default=(0.0, 0.0, 2.0, 0.0, 0.0, 0.0),
        metavar="A", help="the platform acceleration (a m/s², alpha rad/s², base frame) of the "
        "map's accel_kg column (default 0 0 2 0 0 0)",
    )
    parser.add_argument(
        "--payload-kg", type=float, default=3.0,
        help="payload whose worst holding torque the map gives (default 3 kg)",
    )
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    resolution = args.resolution
    if resolution is None:
        resolution = 0.006 if args.quick else 0.002
    if not (math.isfinite(resolution) and 0.0 < resolution <= 0.05):
        parser.error(f"--resolution must be in (0, 0.05] m, got {resolution}")
    path = args.geometry if args.geometry is not None else default_geometry_path()
    try:
        g = Geometry.from_yaml(path)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    a = analyse(g, resolution, quick=args.quick)
    t = time.perf_counter()
    files = write_plots(a, g, out)
    a.report["timings_s"]["plots_s"] = round(time.perf_counter() - t, 3)
    t = time.perf_counter()
    try:
        inertia = Inertia.from_yaml(args.inertia or default_inertia_path())
        cm = capacity_map(DynamicsModel(g, inertia), a.voxels, args.payload_com,
                          args.payload_accel, args.payload_kg)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    files += write_capacity(cm, out, g.home_height)
    a.report["timings_s"]["capacity_s"] = round(time.perf_counter() - t, 3)
    a.report["payload_capacity"] = cm.report((0.0, 0.0, g.home_height))
    a.report["files"] = [p.name for p in files] + ["workspace.json"]
    a.report["run_time_s"] = round(time.perf_counter() - t0, 3)
    (out / "workspace.json").write_text(json.dumps(a.report, indent=2) + "\n", encoding="utf-8")
    print(summary(a.report))
    cap = a.report["payload_capacity"]
    print(f"payload capacity (point payload at {cap['payload_com_m']} m): held still "
          f"{cap['static_capacity_kg']['min']:.2f} .. {cap['static_capacity_kg']['max']:.2f} kg "
          f"over {cap['nodes']} nodes, {cap['at_home']['static_capacity_kg']:.2f} kg at home; "
          f"in {cap['acceleration'][:3]} m/s² {cap['accel_capacity_kg']['min']:.2f} kg at least")
    print(f"wrote {out / 'workspace.json'} and {len(files)} figure and table files")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
