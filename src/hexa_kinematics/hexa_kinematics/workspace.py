"""Workspace analysis of the ring-driven 6-DOF parallel mechanism (ROS-free).

Conventions (docs/mechanism.md, REP-103): positions are of the ``hexa_platform`` origin (the
platform centroid) in ``hexa_base`` (origin at the ring centre, z up), in metres; angles are in
radians in code and in degrees in the report (keys ending in ``_deg``). A pose is feasible when
:func:`hexa_kinematics.inverse_batch` accepts it, i.e. every constraint holds: vertex heights in
``(0, l)``, the rods' reach circles meet the ring, carriage gap and cyclic order, drive limits and
joint cones.

What is computed (:func:`analyse`):

* the constant-orientation workspace (level, yaw 0) on a voxel grid whose nodes are spaced
  ``resolution`` apart over the box ``|x|, |y| <= R``, ``0 < z < l``, which contains every
  feasible position (a vertex must be above the base, below ``l``, and within ``R + l`` of the
  axis; the box test below checks the first two bounds numerically). Each node stands for a cube of
  side ``resolution``, so the volume is ``count * resolution**3``;
* the z range on the axis and the x and y ranges through home, refined by bisection to 1e-6 m;
* xy sections at several heights and the xz / yz sections through the axis;
* the maximum tilt map at home height: for each (x, y), the largest ``theta`` such that tilting
  the level platform by every angle in ``[0, theta]`` about every sampled horizontal axis
  ``u = (cos alpha, sin alpha, 0)`` is feasible (coarse scan in 1 degree steps, then bisection);
* the condition number map (:func:`hexa_kinematics.condition_number_batch`) at home height;
* a 360 degree yaw sweep at home (yaw is unlimited by design: a yaw turn shifts all six drives).

Run ``python -m hexa_kinematics.workspace --out out`` (``make workspace``); it writes
``workspace.json`` and PNG figures into ``--out``. matplotlib is imported only by the plotting
functions, so importing this module for the analysis stays fast.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .geometry import Geometry, default_geometry_path
from .inverse import inverse_batch
from .jacobian import condition_number_batch

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: Level orientation, yaw 0, as a quaternion (x, y, z, w).
LEVEL: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
#: Poses per call of inverse_batch (bounds the memory of the scans to a few tens of MB).
CHUNK = 1 << 18
#: Bisection tolerance for boundary distances (m) and tilt angles (rad).
LENGTH_TOLERANCE = 1e-6
ANGLE_TOLERANCE = math.radians(0.01)

FILES = (
    "workspace_xy_slices.png",
    "workspace_sections.png",
    "workspace_overview.png",
    "tilt_map.png",
    "condition_map.png",
)


# ---------------------------------------------------------------------------------- feasibility
def feasible(
    geometry: Geometry, positions: npt.ArrayLike, quaternion: Sequence[float] = LEVEL
) -> BoolArray:
    """Feasibility of ``positions`` (N, 3) in metres, all at one orientation (quaternion xyzw).

    Works in chunks of :data:`CHUNK` poses so that large grids need little memory.
    """
    P = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    n = P.shape[0]
    out = np.empty(n, dtype=np.bool_)
    # A real array, not a broadcast view: inverse_batch normalises a 1-row input in place.
    Q = np.tile(np.asarray(quaternion, dtype=np.float64), (min(n, CHUNK), 1))
    for s in range(0, n, CHUNK):
        e = min(n, s + CHUNK)
        _, out[s:e] = inverse_batch(geometry, P[s:e], Q[: e - s])
    return out


def feasible_poses(
    geometry: Geometry, positions: npt.ArrayLike, quaternions: npt.ArrayLike
) -> BoolArray:
    """Feasibility of ``N`` poses: positions (N, 3) in metres, quaternions (N, 4) xyzw."""
    P = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    Q = np.asarray(quaternions, dtype=np.float64).reshape(-1, 4)
    out = np.empty(P.shape[0], dtype=np.bool_)
    for s in range(0, P.shape[0], CHUNK):
        e = min(P.shape[0], s + CHUNK)
        _, out[s:e] = inverse_batch(geometry, P[s:e], Q[s:e])
    return out


def axis_angle_quaternions(axes: npt.ArrayLike, angles: npt.ArrayLike) -> FloatArray:
    """Quaternions (..., 4) xyzw of rotations by ``angles`` (rad) about unit ``axes`` (..., 3)."""
    u = np.asarray(axes, dtype=np.float64)
    t = np.asarray(angles, dtype=np.float64)[..., None] * 0.5
    return np.concatenate([u * np.sin(t), np.cos(t)], axis=-1)


def horizontal_axes(n: int) -> FloatArray:
    """``n`` horizontal unit axes ``(cos alpha, sin alpha, 0)``, alpha = 0, 360/n, ... degrees."""
    alpha = np.arange(n) * (2.0 * math.pi / n)
    return np.stack([np.cos(alpha), np.sin(alpha), np.zeros(n)], axis=1)


# ------------------------------------------------------------------------ constant orientation
@dataclass(frozen=True)
class VoxelWorkspace:
    """Feasible mask of one orientation on a regular grid of nodes (metres).

    ``feasible[i, j, k]`` is the pose at ``(xs[i], ys[j], zs[k])``; each node stands for a cube of
    side ``resolution`` centred on it.
    """

    xs: FloatArray
    ys: FloatArray
    zs: FloatArray
    feasible: BoolArray
    resolution: float

    @property
    def count(self) -> int:
        """Number of feasible nodes."""
        return int(np.count_nonzero(self.feasible))

    @property
    def volume_m3(self) -> float:
        """Workspace volume (m^3): feasible nodes times the cell volume."""
        return self.count * self.resolution**3

    def boundary_hits(self) -> int:
        """Feasible nodes on the faces of the grid box (0 means the box does not clip)."""
        f = self.feasible
        faces = (f[0], f[-1], f[:, 0], f[:, -1], f[:, :, 0], f[:, :, -1])
        return int(sum(np.count_nonzero(face) for face in faces))

    @property
    def clipped(self) -> bool:
        """True if a feasible node lies on the box boundary (the workspace may extend past it)."""
        return self.boundary_hits() > 0

    def bounding_box(self) -> dict[str, list[float]] | None:
        """``{"x": [min, max], "y": ..., "z": ...}`` of the feasible nodes, or None if empty."""
        if self.count == 0:
            return None
        out = {}
        axes = (("x", self.xs, (1, 2)), ("y", self.ys, (0, 2)), ("z", self.zs, (0, 1)))
        for name, axis, other in axes:
            idx = np.flatnonzero(self.feasible.any(axis=other))
            out[name] = [float(axis[idx[0]]), float(axis[idx[-1]])]
        return out

    def index(self, axis: str, value: float) -> int:
        """Index of the grid node nearest ``value`` on ``axis`` ('x', 'y' or 'z')."""
        arr = {"x": self.xs, "y": self.ys, "z": self.zs}[axis]
        return int(np.argmin(np.abs(arr - value)))


def grid_axis(lo: float, hi: float, step: float, *, through_zero: bool = True) -> FloatArray:
    """Nodes ``k * step`` in ``[lo, hi]`` (0 is a node), else ``lo + k * step``."""
    if through_zero:
        k0 = math.ceil(lo / step - 1e-9)
        k1 = math.floor(hi / step + 1e-9)
        return np.arange(k0, k1 + 1, dtype=np.float64) * step
    n = math.floor((hi - lo) / step + 1e-9)
    return lo + np.arange(n + 1, dtype=np.float64) * step


def constant_orientation_workspace(
    geometry: Geometry,
    resolution: float,
    quaternion: Sequence[float] = LEVEL,
    *,
    half_width: float | None = None,
    z_limits: tuple[float, float] | None = None,
) -> VoxelWorkspace:
    """Voxel workspace of the platform origin at one orientation (level, yaw 0 by default).

    The box is ``|x|, |y| <= half_width`` (default the ring radius ``R``) and ``z`` in
    ``z_limits`` (default ``(0, l)``, both ends excluded); nodes are ``k * resolution`` (m).
    A smaller box can be passed to test clipping detection.
    """
    if not resolution > 0.0:
        raise ValueError(f"resolution must be > 0 m, got {resolution!r}")
    w = geometry.ring_radius if half_width is None else float(half_width)
    z0, z1 = (0.0, geometry.rod_length) if z_limits is None else z_limits
    xs = grid_axis(-w, w, resolution)
    zs = grid_axis(z0, z1, resolution)
    zs = zs[(zs > z0) & (zs < z1)] if z_limits is None else zs
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    layer = np.empty((xs.size * xs.size, 3))
    layer[:, 0] = X.ravel()
    layer[:, 1] = Y.ravel()
    mask = np.zeros((xs.size, xs.size, zs.size), dtype=np.bool_)
    for k, z in enumerate(zs):
        layer[:, 2] = z
        mask[:, :, k] = feasible(geometry, layer, quaternion).reshape(X.shape)
    return VoxelWorkspace(xs, xs.copy(), zs, mask, float(resolution))


def section(
    geometry: Geometry,
    xs: FloatArray,
    ys: FloatArray,
    z: float,
    quaternion: Sequence[float] = LEVEL,
) -> BoolArray:
    """Feasible mask (len(xs), len(ys)) of the horizontal section at height ``z`` (m)."""
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    P = np.stack([X.ravel(), Y.ravel(), np.full(X.size, z)], axis=1)
    return feasible(geometry, P, quaternion).reshape(X.shape)


def reach_along(
    geometry: Geometry,
    start: npt.ArrayLike,
    direction: npt.ArrayLike,
    max_distance: float,
    step: float,
    quaternion: Sequence[float] = LEVEL,
) -> float:
    """Distance (m) from a feasible ``start`` along ``direction`` to the first infeasible point.

    Scans at ``step`` then bisects to :data:`LENGTH_TOLERANCE`. Returns ``max_distance`` if no
    infeasible point was found, and 0 if ``start`` itself is infeasible.
    """
    p0 = np.asarray(start, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    s = np.arange(0.0, max_distance + step, step)
    ok = feasible(geometry, p0 + s[:, None] * d, quaternion)
    if not ok[0]:
        return 0.0
    bad = np.flatnonzero(~ok)
    if bad.size == 0:
        return float(max_distance)
    lo, hi = float(s[bad[0] - 1]), float(s[bad[0]])
    while hi - lo > LENGTH_TOLERANCE:
        mid = 0.5 * (lo + hi)
        if feasible(geometry, (p0 + mid * d)[None, :], quaternion)[0]:
            lo = mid
        else:
            hi = mid
    return lo


# ------------------------------------------------------------------------------- orientation
def max_rotation(
    geometry: Geometry,
    positions: npt.ArrayLike,
    axes: npt.ArrayLike,
    *,
    max_angle: float = math.radians(90.0),
    step: float = math.radians(1.0),
    tolerance: float = ANGLE_TOLERANCE,
) -> FloatArray:
    """Largest angle (rad) per position such that rotating the level platform by every angle in
    ``[0, theta]`` about every one of ``axes`` (K, 3; unit vectors in ``hexa_base``) is feasible.

    ``positions`` is (M, 3) in metres. A coarse scan in ``step`` increments finds the first
    infeasible step; bisection then refines ``theta`` inside that step to ``tolerance``.
    NaN where the level pose itself is infeasible; ``max_angle`` where nothing failed.
    """
    P = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    U = np.asarray(axes, dtype=np.float64).reshape(-1, 3)
    m, k = P.shape[0], U.shape[0]
    result = np.full(m, np.nan)
    alive = np.flatnonzero(feasible(geometry, P))

    def all_axes_ok(idx: npt.NDArray[np.intp], theta: FloatArray) -> BoolArray:
        """Feasible at angle theta[j] about every axis, for positions P[idx[j]]."""
        pos = np.repeat(P[idx], k, axis=0)
        quat = axis_angle_quaternions(np.tile(U, (idx.size, 1)), np.repeat(theta, k))
        ok = feasible_poses(geometry, pos, quat).reshape(idx.size, k)
        return np.asarray(ok.all(axis=1), dtype=np.bool_)

    lo = np.zeros(m)
    hi = np.full(m, np.nan)
    theta = 0.0
    while alive.size and theta < max_angle:
        nxt = min(theta + step, max_angle)
        ok = all_axes_ok(alive, np.full(alive.size, nxt))
        failed = alive[~ok]
        lo[failed] = theta
        hi[failed] = nxt
        alive = alive[ok]
        lo[alive] = nxt
        theta = nxt
    result[alive] = max_angle
    refine = np.flatnonzero(np.isfinite(hi))
    a, b = lo[refine], hi[refine]
    while refine.size and np.max(b - a) > tolerance:
        mid = 0.5 * (a + b)
        ok = all_axes_ok(refine, mid)
        a = np.where(ok, mid, a)
        b = np.where(ok, b, mid)
    result[refine] = a
    return result


def tilt_map(
    geometry: Geometry,
    xs: FloatArray,
    ys: FloatArray,
    z: float,
    azimuths: int = 36,
    step: float = math.radians(1.0),
) -> FloatArray:
    """Maximum tilt (rad) in every direction on the grid ``xs`` x ``ys`` at height ``z`` (m).

    Shape (len(xs), len(ys)); NaN where the level pose is infeasible. Axes are
    :func:`horizontal_axes` (``azimuths``), yaw stays 0.
    """
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    P = np.stack([X.ravel(), Y.ravel(), np.full(X.size, z)], axis=1)
    return max_rotation(geometry, P, horizontal_axes(azimuths), step=step).reshape(X.shape)


def condition_map(geometry: Geometry, xs: FloatArray, ys: FloatArray, z: float) -> FloatArray:
    """Condition number (dimensionless, >= 1) of the level pose on ``xs`` x ``ys`` at ``z`` (m).

    NaN where infeasible, inf at a singularity (see :mod:`hexa_kinematics.jacobian`).
    """
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    P = np.stack([X.ravel(), Y.ravel(), np.full(X.size, z)], axis=1)
    out = np.empty(P.shape[0])
    for s in range(0, P.shape[0], CHUNK // 8):
        e = min(P.shape[0], s + CHUNK // 8)
        out[s:e] = condition_number_batch(geometry, P[s:e], np.tile(LEVEL, (e - s, 1)))
    return out.reshape(X.shape)


def yaw_sweep(geometry: Geometry, position: npt.ArrayLike, samples: int = 360) -> dict[str, Any]:
    """Feasibility of ``samples`` yaws in [0, 360) degrees (level) at ``position`` (m).

    Returns the feasible count, whether the full turn is feasible, and the drive travel (deg) of
    the continuous (unwrapped) solution over the sweep, which is ``360 * (samples-1)/samples`` for
    every drive when a yaw turn simply shifts all six carriages.
    """
    yaw = np.arange(samples) * (2.0 * math.pi / samples)
    Q = axis_angle_quaternions(np.tile([0.0, 0.0, 1.0], (samples, 1)), yaw)
    P = np.tile(np.asarray(position, dtype=np.float64), (samples, 1))
    angles, ok = inverse_batch(geometry, P, Q, continuous=True)
    travel = None
    if ok.all():
        travel = [round(math.degrees(float(v)), 6) for v in angles[-1] - angles[0]]
    return {
        "samples": samples,
        "feasible": int(np.count_nonzero(ok)),
        "full_turn": bool(ok.all()),
        "drive_travel_deg": travel,
    }


def full_yaw_region(
    geometry: Geometry, xs: FloatArray, ys: FloatArray, z: float, samples: int = 360
) -> BoolArray:
    """Mask (len(xs), len(ys)) of the level section at ``z`` where every sampled yaw is feasible."""
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    P = np.stack([X.ravel(), Y.ravel(), np.full(X.size, z)], axis=1)
    base = feasible(geometry, P)
    out = np.zeros(P.shape[0], dtype=np.bool_)
    idx = np.flatnonzero(base)
    yaw = np.arange(samples) * (2.0 * math.pi / samples)
    Qy = axis_angle_quaternions(np.tile([0.0, 0.0, 1.0], (samples, 1)), yaw)
    per = max(1, CHUNK // samples)
    for s in range(0, idx.size, per):
        sub = idx[s : s + per]
        pos = np.repeat(P[sub], samples, axis=0)
        quat = np.tile(Qy, (sub.size, 1))
        out[sub] = feasible_poses(geometry, pos, quat).reshape(sub.size, samples).all(axis=1)
    return out.reshape(X.shape)


# ---------------------------------------------------------------------------------- analysis
@dataclass
class Analysis:
    """Everything :func:`analyse` computed: the JSON report and the arrays for the plots."""

    report: dict[str, Any]
    voxels: VoxelWorkspace
    map_xs: FloatArray
    map_ys: FloatArray
    home_section: BoolArray
    tilt_deg: FloatArray
    condition: FloatArray
    full_yaw: BoolArray


def _window(mask: BoolArray, xs: FloatArray, ys: FloatArray, margin: float) -> tuple[float, ...]:
    ix = np.flatnonzero(mask.any(axis=1))
    iy = np.flatnonzero(mask.any(axis=0))
    return (
        float(xs[ix[0]]) - margin,
        float(xs[ix[-1]]) + margin,
        float(ys[iy[0]]) - margin,
        float(ys[iy[-1]]) + margin,
    )


def analyse(
    geometry: Geometry,
    resolution: float = 0.002,
    *,
    quick: bool = False,
    log: Callable[[str], None] | None = None,
) -> Analysis:
    """Run the whole analysis for ``geometry`` with voxel step ``resolution`` (m).

    ``quick`` uses 24 tilt azimuths, 2 degree coarse tilt steps, coarser maps and 72 yaw samples
    per point for the full-yaw region (the home yaw sweep always uses 360 samples).
    """
    say = log or (lambda _msg: None)
    g = geometry
    t0 = time.perf_counter()
    h = g.home_height
    home = np.array([0.0, 0.0, h])
    timings: dict[str, float] = {}

    def lap(name: str, since: float) -> float:
        now = time.perf_counter()
        timings[name] = round(now - since, 3)
        return now

    # 1. constant orientation workspace
    t = time.perf_counter()
    vox = constant_orientation_workspace(g, resolution)
    bbox = vox.bounding_box()
    if bbox is None:
        raise RuntimeError("no feasible level pose on the grid; is the resolution too coarse?")
    home_inside = bool(feasible(g, home[None, :])[0])
    reach = 2.0 * g.ring_radius
    fine = resolution / 4.0
    z_lo = h - reach_along(g, home, (0, 0, -1), h, fine)
    z_hi = h + reach_along(g, home, (0, 0, 1), g.rod_length - h, fine)
    x_lo = -reach_along(g, home, (-1, 0, 0), reach, fine)
    x_hi = reach_along(g, home, (1, 0, 0), reach, fine)
    y_lo = -reach_along(g, home, (0, -1, 0), reach, fine)
    y_hi = reach_along(g, home, (0, 1, 0), reach, fine)
    t = lap("voxels_s", t)
    say(f"voxel grid {vox.feasible.shape} at {resolution * 1e3:g} mm: {vox.count} feasible")

    # 2. maps at home height (finer than the voxels: 2-D is cheap)
    map_step = resolution * (2.0 if quick else 0.5)
    wide = grid_axis(-g.ring_radius, g.ring_radius, map_step)
    sec_wide = section(g, wide, wide, h)
    x0, x1, y0, y1 = _window(sec_wide, wide, wide, 3 * map_step)
    mxs = grid_axis(x0, x1, map_step)
    mys = grid_axis(y0, y1, map_step)
    sec = section(g, mxs, mys, h)
    ix = np.flatnonzero(sec.any(axis=1))
    iy = np.flatnonzero(sec.any(axis=0))
    area = float(np.count_nonzero(sec)) * map_step**2
    t = lap("section_s", t)

    azimuths = 24 if quick else 36
    tilt_step = math.radians(2.0 if quick else 1.0)
    tilt = np.degrees(tilt_map(g, mxs, mys, h, azimuths, tilt_step))
    axes = horizontal_axes(azimuths)
    at_home = home[None, :]

    def single(axis: Sequence[float]) -> float:
        return float(np.degrees(max_rotation(g, at_home, [axis], step=math.radians(0.5))[0]))

    roll_pos, roll_neg = single((1.0, 0.0, 0.0)), single((-1.0, 0.0, 0.0))
    pitch_pos, pitch_neg = single((0.0, 1.0, 0.0)), single((0.0, -1.0, 0.0))
    tilt_home = float(np.degrees(max_rotation(g, at_home, axes, step=math.radians(0.5))[0]))
    t = lap("tilt_s", t)

    cond = condition_map(g, mxs, mys, h)
    cond_home = float(condition_number_batch(g, at_home, np.array([LEVEL]))[0])
    finite = cond[np.isfinite(cond)]
    t = lap("condition_s", t)

    yaw_home = yaw_sweep(g, home, 360)
    yaw_samples = 72 if quick else 360
    full_yaw = full_yaw_region(g, mxs, mys, h, yaw_samples)
    t = lap("yaw_s", t)

    hits = vox.boundary_hits()
    report: dict[str, Any] = {
        "tool": "hexa_kinematics.workspace",
        "geometry": g.to_mapping(),
        "geometry_source": g.source,
        "quick": quick,
        "resolution_m": resolution,
        "map_resolution_m": map_step,
        "home_position_m": [0.0, 0.0, h],
        "home_height_m": h,
        "home_inside": home_inside,
        "orientation": "level (roll = pitch = 0), yaw 0",
        "grid_box_m": {
            "x": [float(vox.xs[0]), float(vox.xs[-1])],
            "y": [float(vox.ys[0]), float(vox.ys[-1])],
            "z": [float(vox.zs[0]), float(vox.zs[-1])],
        },
        "grid_shape": list(vox.feasible.shape),
        "voxels_feasible": vox.count,
        "volume_m3": vox.volume_m3,
        "volume_l": vox.volume_m3 * 1e3,
        "box_clipped": hits > 0,
        "box_boundary_feasible_voxels": hits,
        "box_check": (
            "ok: no feasible voxel on the grid box boundary, the box contains the workspace"
            if hits == 0
            else f"CLIPPED: {hits} feasible voxels on the grid box boundary"
        ),
        "bounding_box_m": bbox,
        "z_range_m": [z_lo, z_hi],
        "x_range_through_home_m": [x_lo, x_hi],
        "y_range_through_home_m": [y_lo, y_hi],
        "x_extent_at_home_height_m": [float(mxs[ix[0]]), float(mxs[ix[-1]])],
        "y_extent_at_home_height_m": [float(mys[iy[0]]), float(mys[iy[-1]])],
        "section_area_at_home_height_m2": area,
        "tilt_azimuths": azimuths,
        "max_roll_deg_at_home": min(roll_pos, roll_neg),
        "max_roll_positive_deg_at_home": roll_pos,
        "max_roll_negative_deg_at_home": roll_neg,
        "max_pitch_deg_at_home": min(pitch_pos, pitch_neg),
        "max_pitch_positive_deg_at_home": pitch_pos,
        "max_pitch_negative_deg_at_home": pitch_neg,
        "max_tilt_deg_at_home": tilt_home,
        "max_tilt_deg_on_home_section": float(np.nanmax(tilt)),
        "tilt_10deg_area_at_home_height_m2": float(np.count_nonzero(tilt >= 10.0)) * map_step**2,
        "condition_number_at_home": cond_home,
        "condition_number_on_home_section": {
            "min": float(finite.min()),
            "median": float(np.median(finite)),
            "p95": float(np.percentile(finite, 95)),
            "max": float(finite.max()),
        },
        "yaw_samples_at_home": yaw_home["samples"],
        "yaw_feasible_samples_at_home": yaw_home["feasible"],
        "yaw_full_turn_at_home": yaw_home["full_turn"],
        "yaw_drive_travel_deg_at_home": yaw_home["drive_travel_deg"],
        "yaw_samples_per_point_for_region": yaw_samples,
        "full_yaw_area_at_home_height_m2": float(np.count_nonzero(full_yaw)) * map_step**2,
        "timings_s": timings,
    }
    report["analysis_time_s"] = round(time.perf_counter() - t0, 3)
    return Analysis(report, vox, mxs, mys, sec, tilt, cond, full_yaw)


# ---------------------------------------------------------------------------------- plotting
def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update(
        {
            "figure.dpi": 100,
            "savefig.dpi": 110,
            "font.size": 9,
            "axes.titlesize": 10,
            "axes.grid": True,
            "grid.alpha": 0.25,
            "grid.linewidth": 0.6,
        }
    )
    return plt


def _edges(c: FloatArray) -> FloatArray:
    """Cell edges (for pcolormesh) of equally spaced node coordinates ``c``."""
    d = c[1] - c[0] if c.size > 1 else 1.0
    return np.concatenate([c - d / 2, [c[-1] + d / 2]])


MM = 1e3  # plots are in millimetres: the workspace is a few centimetres across


def _log_colorbar_ticks(cb: Any, vmin: float, vmax: float) -> None:
    """Plain-number ticks (1, 2, 3, 5, 10, ...) on a log-scale colorbar."""
    from matplotlib.ticker import NullFormatter

    ticks = [t * 10**e for e in range(0, 4) for t in (1, 1.5, 2, 3, 5, 7)]
    ticks = [t for t in ticks if vmin <= t <= vmax] or [vmin, vmax]
    cb.set_ticks(ticks)
    cb.set_ticklabels([f"{t:g}" for t in ticks])
    cb.ax.yaxis.set_minor_formatter(NullFormatter())


def plot_xy_slices(a: Analysis, g: Geometry, path: Path, n: int = 9) -> None:
    """Small multiples of the level workspace's xy sections at ``n`` heights (PNG)."""
    plt = _pyplot()
    from matplotlib.colors import ListedColormap

    vox = a.voxels
    zs = vox.zs[vox.feasible.any(axis=(0, 1))]
    heights = np.linspace(zs[0], zs[-1], n + 2)[1:-1]
    ref = vox.feasible[:, :, vox.index("z", g.home_height)]
    win = _window(np.asarray(vox.feasible.any(axis=2)), vox.xs, vox.ys, 4 * vox.resolution)
    cols = 3
    rows = math.ceil(n / cols)
    fig, axs = plt.subplots(rows, cols, figsize=(8.2, 2.75 * rows + 0.5), sharex=True, sharey=True)
    cmap = plt.get_cmap("viridis")
    ex, ey = _edges(vox.xs) * MM, _edges(vox.ys) * MM
    for i, ax in enumerate(np.ravel(axs)):
        if i >= n:
            ax.axis("off")
            continue
        k = vox.index("z", float(heights[i]))
        z = vox.zs[k]
        m = vox.feasible[:, :, k]
        colour = cmap((z - zs[0]) / max(zs[-1] - zs[0], 1e-12) * 0.85)
        ax.pcolormesh(
            ex,
            ey,
            np.where(m, 1.0, np.nan).T,
            cmap=ListedColormap([colour]),
            shading="flat",
            rasterized=True,
        )
        ax.contour(
            vox.xs * MM,
            vox.ys * MM,
            ref.T.astype(float),
            levels=[0.5],
            colors="0.35",
            linewidths=0.9,
            linestyles="--",
        )
        ax.plot(0, 0, marker="+", color="crimson", ms=9, mew=1.6)
        area = np.count_nonzero(m) * vox.resolution**2 * 1e4
        ax.set_title(f"z = {z * MM:.0f} mm   ({area:.0f} cm²)")
        ax.set_aspect("equal")
        ax.set_xlim(win[0] * MM, win[1] * MM)
        ax.set_ylim(win[2] * MM, win[3] * MM)
        if i % cols == 0:
            ax.set_ylabel("y [mm]")
        if i >= n - cols:
            ax.set_xlabel("x [mm]")
    fig.suptitle(
        "Level workspace (yaw 0): horizontal sections of the reachable platform-centre positions\n"
        f"dashed: section at home height z = {g.home_height * MM:.1f} mm;  + : axis x = y = 0",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_sections(a: Analysis, g: Geometry, path: Path) -> None:
    """xz (y = 0) and yz (x = 0) sections through the axis, coloured by condition number (PNG)."""
    plt = _pyplot()
    from matplotlib.colors import LogNorm

    vox = a.voxels
    R, rod, h = g.ring_radius, g.rod_length, g.home_height
    iy0, ix0 = vox.index("y", 0.0), vox.index("x", 0.0)
    masks = {"xz": vox.feasible[:, iy0, :], "yz": vox.feasible[ix0, :, :]}
    conds: dict[str, FloatArray] = {}
    for name, m in masks.items():
        ii, kk = np.nonzero(m)
        P = np.zeros((ii.size, 3))
        if name == "xz":
            P[:, 0] = vox.xs[ii]
        else:
            P[:, 1] = vox.ys[ii]
        P[:, 2] = vox.zs[kk]
        c = np.full(m.shape, np.nan)
        c[ii, kk] = condition_number_batch(g, P, np.tile(LEVEL, (ii.size, 1)))
        conds[name] = c
    allc = np.concatenate([c[np.isfinite(c)] for c in conds.values()])
    vmin, vmax = max(1.0, float(allc.min())), float(np.percentile(allc, 99))
    norm = LogNorm(vmin=vmin, vmax=vmax)
    # Home geometry for context: carriages and vertices.
    q = np.asarray(g.home_angles)
    A = np.stack([R * np.cos(q), R * np.sin(q), np.zeros(6)], axis=1)
    C = np.array([[vx, vy, h] for vx, vy in g.vertices_local])
    fig, axs = plt.subplots(1, 2, figsize=(10.5, 4.3), sharey=True, layout="constrained")
    mesh = None
    for ax, name, horiz, col in ((axs[0], "xz", vox.xs, 0), (axs[1], "yz", vox.ys, 1)):
        for k in range(6):
            c = C[k // 2]
            ax.plot([A[k, col] * MM, c[col] * MM], [0, h * MM], color="0.7", lw=1.0, zorder=1)
        tri = np.vstack([C, C[:1]])
        ax.plot(tri[:, col] * MM, tri[:, 2] * MM, color="0.45", lw=2.0, zorder=2)
        ax.plot(
            [-R * MM, R * MM],
            [0, 0],
            color="0.2",
            lw=4,
            solid_capstyle="butt",
            zorder=2,
            label=f"ring (R = {R * MM:.0f} mm)",
        )
        ax.plot(A[:, col] * MM, np.zeros(6), "s", color="0.2", ms=5, zorder=3)
        mesh = ax.pcolormesh(
            _edges(horiz) * MM,
            _edges(vox.zs) * MM,
            conds[name].T,
            norm=norm,
            cmap="viridis",
            shading="flat",
            zorder=3,
            rasterized=True,
        )
        ax.contour(
            horiz * MM,
            vox.zs * MM,
            masks[name].T.astype(float),
            levels=[0.5],
            colors="k",
            linewidths=0.8,
            zorder=4,
        )
        ax.plot(
            0,
            h * MM,
            marker="+",
            color="crimson",
            ms=11,
            mew=1.8,
            zorder=5,
            label=f"home (z = {h * MM:.1f} mm)",
        )
        ax.axhline(rod * MM, color="0.6", ls=":", lw=0.8)
        ax.text(-R * MM, rod * MM + 4, f"z = l = {rod * MM:.0f} mm", fontsize=7, color="0.4")
        ax.set_aspect("equal")
        ax.set_xlim(-R * MM * 1.08, R * MM * 1.08)
        ax.set_ylim(-15, rod * MM + 20)
        ax.set_xlabel(f"{name[0]} [mm]")
        plane = "y = 0" if name == "xz" else "x = 0"
        ax.set_title(f"{name} section through the axis ({plane})")
    axs[0].set_ylabel("z [mm]")
    axs[0].legend(loc="upper right", fontsize=7, framealpha=0.9)
    cb = fig.colorbar(mesh, ax=axs, shrink=0.8, pad=0.01)
    cb.set_label("condition number κ (log scale)")
    _log_colorbar_ticks(cb, vmin, vmax)
    fig.suptitle(
        "Level workspace (yaw 0), coloured by condition number, with the mechanism at "
        "home projected (grey)",
        fontsize=10,
    )
    fig.savefig(path)
    plt.close(fig)


def plot_overview(a: Analysis, g: Geometry, path: Path) -> None:
    """Top view: ring, carriages and platform at home, and the workspace footprint (PNG)."""
    plt = _pyplot()

    R, h = g.ring_radius, g.home_height
    vox = a.voxels
    names = ("A1", "B1", "A2", "B2", "A3", "B3")
    q = np.asarray(g.home_angles)
    A = np.stack([R * np.cos(q), R * np.sin(q)], axis=1)
    C = np.array(g.vertices_local)
    fig, ax = plt.subplots(figsize=(5.4, 6.0))
    t = np.linspace(0, 2 * math.pi, 361)
    ax.plot(R * np.cos(t) * MM, R * np.sin(t) * MM, color="0.25", lw=3, label="ring")
    for k in range(6):
        c = C[k // 2]
        ax.plot([A[k, 0] * MM, c[0] * MM], [A[k, 1] * MM, c[1] * MM], color="0.6", lw=1.2)
        ax.plot(*(A[k] * MM), "s", color="tab:blue", ms=7)
        r = 1.17
        ax.annotate(
            f"{names[k]}\n{math.degrees(q[k]) % 360:.0f}°",
            A[k] * MM * r,
            ha="center",
            va="center",
            fontsize=8,
        )
    tri = np.vstack([C, C[:1]]) * MM
    ax.fill(tri[:, 0], tri[:, 1], color="tab:orange", alpha=0.25)
    ax.plot(tri[:, 0], tri[:, 1], color="tab:orange", lw=1.8, label="platform at home")
    for i, c in enumerate(C):
        offset = ((6, 4), (-14, -12), (4, -12))[i]
        ax.annotate(
            f"C{i + 1}",
            c * MM,
            xytext=offset,
            textcoords="offset points",
            fontsize=8,
            color="tab:orange",
        )
    foot = vox.feasible.any(axis=2)
    ax.contourf(
        vox.xs * MM,
        vox.ys * MM,
        foot.T.astype(float),
        levels=[0.5, 1.5],
        colors=["tab:green"],
        alpha=0.45,
    )
    ax.contour(
        vox.xs * MM,
        vox.ys * MM,
        a.voxels.feasible[:, :, vox.index("z", h)].T.astype(float),
        levels=[0.5],
        colors="darkgreen",
        linewidths=1.0,
    )
    ax.plot([], [], color="tab:green", lw=6, alpha=0.45, label="level workspace (all z)")
    ax.plot([], [], color="darkgreen", lw=1, label="... at home height")
    ax.plot(0, 0, "+", color="crimson", ms=10, mew=1.8)
    ax.set_aspect("equal")
    lim = R * MM * 1.3
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(f"Top view at home (z = {h * MM:.1f} mm): carriages, rods, platform")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=2, fontsize=7.5, frameon=False)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _map_axes(ax: Any, a: Analysis, g: Geometry) -> None:
    ax.contour(
        a.map_xs * MM,
        a.map_ys * MM,
        a.home_section.T.astype(float),
        levels=[0.5],
        colors="k",
        linewidths=0.9,
    )
    ax.plot(0, 0, "+", color="crimson", ms=11, mew=1.8, label="home")
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")


def plot_tilt_map(a: Analysis, g: Geometry, path: Path) -> None:
    """Heat map of the maximum tilt in every direction at home height (PNG, degrees)."""
    plt = _pyplot()

    rep = a.report
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    mesh = ax.pcolormesh(
        _edges(a.map_xs) * MM,
        _edges(a.map_ys) * MM,
        a.tilt_deg.T,
        cmap="magma",
        vmin=0.0,
        shading="flat",
        rasterized=True,
    )
    levels = [lv for lv in (5, 10, 15, 20, 25, 30) if lv < np.nanmax(a.tilt_deg)]
    if levels:
        cs = ax.contour(
            a.map_xs * MM,
            a.map_ys * MM,
            a.tilt_deg.T,
            levels=levels,
            colors="w",
            linewidths=0.6,
            alpha=0.8,
        )
        ax.clabel(cs, fmt="%d°", fontsize=7)
    _map_axes(ax, a, g)
    cb = fig.colorbar(mesh, ax=ax, shrink=0.9)
    cb.set_label("max tilt in every direction [deg]")
    ax.set_title(
        f"Maximum tilt at home height z = {g.home_height * MM:.1f} mm "
        f"({rep['tilt_azimuths']} tilt axes, yaw 0)\n"
        f"at home: all directions {rep['max_tilt_deg_at_home']:.1f}°, "
        f"roll ±{rep['max_roll_deg_at_home']:.1f}°, pitch ±{rep['max_pitch_deg_at_home']:.1f}°"
    )
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_condition_map(a: Analysis, g: Geometry, path: Path) -> None:
    """Heat map of the Jacobian condition number at home height, log colour scale (PNG)."""
    plt = _pyplot()
    from matplotlib.colors import LogNorm

    c = a.condition
    finite = c[np.isfinite(c)]
    vmax = float(np.percentile(finite, 99))
    vmin = max(1.0, float(finite.min()))
    norm = LogNorm(vmin=vmin, vmax=vmax)
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    mesh = ax.pcolormesh(
        _edges(a.map_xs) * MM,
        _edges(a.map_ys) * MM,
        np.clip(c, None, vmax).T,
        norm=norm,
        cmap="viridis",
        shading="flat",
        rasterized=True,
    )
    levels = [lv for lv in (2, 3, 5, 10, 20, 50, 100) if finite.min() < lv < vmax]
    if levels:
        cs = ax.contour(
            a.map_xs * MM, a.map_ys * MM, c.T, levels=levels, colors="w", linewidths=0.6, alpha=0.8
        )
        ax.clabel(cs, fmt="%g", fontsize=7)
    if a.full_yaw.any() and not a.full_yaw[a.home_section].all():
        ax.contour(
            a.map_xs * MM,
            a.map_ys * MM,
            a.full_yaw.T.astype(float),
            levels=[0.5],
            colors="crimson",
            linewidths=1.0,
            linestyles="--",
        )
        ax.plot([], [], color="crimson", ls="--", lw=1, label="full 360° yaw inside")
    _map_axes(ax, a, g)
    cb = fig.colorbar(mesh, ax=ax, shrink=0.9, extend="max")
    cb.set_label("condition number κ (log scale, clipped at 99th percentile)")
    _log_colorbar_ticks(cb, vmin, vmax)
    ax.set_title(
        f"Jacobian condition number, level pose, z = {g.home_height * MM:.1f} mm\n"
        f"κ at home = {a.report['condition_number_at_home']:.2f}"
    )
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_plots(a: Analysis, g: Geometry, out: Path) -> list[Path]:
    """Write every figure of :data:`FILES` into ``out``; returns their paths."""
    paths = [out / name for name in FILES]
    plot_xy_slices(a, g, paths[0])
    plot_sections(a, g, paths[1])
    plot_overview(a, g, paths[2])
    plot_tilt_map(a, g, paths[3])
    plot_condition_map(a, g, paths[4])
    return paths


# ---------------------------------------------------------------------------------------- CLI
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
    a.report["files"] = [p.name for p in files] + ["workspace.json"]
    a.report["run_time_s"] = round(time.perf_counter() - t0, 3)
    (out / "workspace.json").write_text(json.dumps(a.report, indent=2) + "\n", encoding="utf-8")
    print(summary(a.report))
    print(f"wrote {out / 'workspace.json'} and {len(files)} PNG files")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
