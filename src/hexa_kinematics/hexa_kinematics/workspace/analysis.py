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
``workspace.json`` and PNG figures into ``--out`` (:mod:`.plots`, :mod:`.cli`). matplotlib is
imported only by the plotting functions, so importing the analysis stays fast.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..geometry import Geometry
from ..inverse import inverse_batch
from ..jacobian import condition_number_batch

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
