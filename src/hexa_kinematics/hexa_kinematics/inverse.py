"""Closed-form inverse kinematics (docs/mechanism.md).

Per vertex ``Ci = p + Rot ci``: ``rho_i = sqrt(l^2 - z_i^2)`` (needs ``0 < z_i < l``),
``d_i = |(x_i, y_i)|`` (needs ``d_i > 0``), ``beta_i = atan2(y_i, x_i)``,
``cos gamma_i = (R^2 + d_i^2 - rho_i^2) / (2 R d_i)`` (needs ``|cos gamma_i| < 1``),
``q_Ai = beta_i + gamma_i``, ``q_Bi = beta_i - gamma_i``.

Angles are continuous: each is unwrapped next to a reference (the last setpoint, or home), never
folded into (-pi, pi]. :func:`inverse` is pure-Python float math (a few microseconds per pose);
:func:`inverse_batch` is the numpy version for many poses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from hexa_runtime.joints import CYCLIC_ORDER, JOINT_NAMES

from . import native
from .errors import UnreachableError
from .pose import Pose

if TYPE_CHECKING:  # the IK reads a Geometry's fields; geometry.py imports this module
    from .geometry import Geometry

TAU = 2.0 * math.pi
PI = math.pi

_fast = native.fast
COMPILED = native.COMPILED  #: True when the compiled fast path is in use (re-exported)
_ORDER_NAMES = tuple(JOINT_NAMES[i] for i in CYCLIC_ORDER)

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


def _reference(geometry: Geometry, reference: Sequence[float] | None) -> Sequence[float]:
    if reference is None:
        return geometry.home_angles
    try:
        r0, r1, r2, r3, r4, r5 = reference
        total = float(r0 + r1 + r2 + r3 + r4 + r5)
    except (TypeError, ValueError):
        raise ValueError(f"reference must be 6 drive angles (rad), got {reference!r}") from None
    if total - total != 0.0:  # NaN or inf somewhere
        raise ValueError(f"reference must be 6 finite drive angles (rad), got {tuple(reference)}")
    return reference


def _constants(
    g: Geometry,
) -> tuple[float, float, float, float, float, float, tuple[tuple[float, float], ...]]:
    """Per-geometry constants of the scalar IK, cached on the (frozen) geometry object."""
    c = g.__dict__.get("_ik_constants")
    if c is None:
        rod = g.rod_length
        cone = g.joint_cone_limit
        cone_min = -2.0 * rod if cone is None else rod * math.cos(cone)
        R = g.ring_radius
        c = (R, rod, rod * rod, R * R, 2.0 * R, cone_min, g.vertices_local)
        object.__setattr__(g, "_ik_constants", c)
    return c


def _raise_height(g: Geometry, vertex: int, z: float, d2: float) -> None:
    if not 0.0 < z < g.rod_length:
        raise UnreachableError(
            "height", f"z = {z:.6g} m must be in (0, l = {g.rod_length:.6g} m)", vertex=vertex
        )
    raise UnreachableError(
        "circle intersection", "the vertex is above the ring centre (d = 0)", vertex=vertex
    )


def _raise_cone(g: Geometry, vertex: int, z: float, da: float, db: float) -> None:
    rod = g.rod_length
    limit = math.degrees(g.joint_cone_limit or math.pi)
    if z < rod * math.cos(math.radians(limit)):
        raise UnreachableError(
            "joint cone",
            f"carriage joints would tilt {math.degrees(math.acos(z / rod)):.3f} deg from "
            f"vertical, limit {limit:.3f} deg",
            vertex=vertex,
        )
    worst = max(-1.0, min(1.0, min(da, db) / rod))
    raise UnreachableError(
        "joint cone",
        f"platform joint would tilt {math.degrees(math.acos(worst)):.3f} deg from the platform "
        f"normal, limit {limit:.3f} deg",
        vertex=vertex,
    )


def check_angles(geometry: Geometry, q: Sequence[float]) -> None:
    """Raise :class:`UnreachableError` if drive angles break the carriage gap, order or limits."""
    # Counter-clockwise steps between neighbours, in CYCLIC_ORDER (B1, A3, B2, A1, B3, A2).
    a1, b1, a2, b2, a3, b3 = q
    d0 = (a3 - b1) % TAU
    d1 = (b2 - a3) % TAU
    d2 = (a1 - b2) % TAU
    d3 = (b3 - a1) % TAU
    d4 = (a2 - b3) % TAU
    d5 = (b1 - a2) % TAU
    gap = geometry.min_carriage_gap
    if (
        d0 < gap
        or d1 < gap
        or d2 < gap
        or d3 < gap
        or d4 < gap
        or d5 < gap
        or abs(d0 + d1 + d2 + d3 + d4 + d5 - TAU) > 1e-6
    ):
        _raise_gap(geometry, (d0, d1, d2, d3, d4, d5))
    limits = geometry.drive_limits
    if limits is not None:
        for name, v, (lo, hi) in zip(JOINT_NAMES, q, limits, strict=True):
            if not lo <= v <= hi:
                raise UnreachableError(
                    "drive limits",
                    f"{name} would be at {math.degrees(v):.3f} deg, "
                    f"allowed [{math.degrees(lo):.3f}, {math.degrees(hi):.3f}] deg",
                    drive=name,
                )


def _raise_gap(g: Geometry, steps: tuple[float, ...]) -> None:
    if abs(sum(steps) - TAU) > 1e-6:
        raise UnreachableError(
            "carriage order",
            "carriages would have to pass each other; the counter-clockwise order must stay "
            + " -> ".join(_ORDER_NAMES),
        )
    k = min(range(6), key=steps.__getitem__)
    a, b = _ORDER_NAMES[k], _ORDER_NAMES[(k + 1) % 6]
    raise UnreachableError(
        "carriage gap",
        f"{a} and {b} would be {math.degrees(steps[k]):.3f} deg apart; "
        f"the minimum is {math.degrees(g.min_carriage_gap):.3f} deg",
        drive=b,
    )


def c_constants(g: Geometry) -> tuple[float, ...]:
    """The geometry as the flat tuple of floats that ``_fastkin`` reads (cached on ``g``)."""
    c = g.__dict__.get("_c_constants")
    if c is None:
        cone = g.joint_cone_limit
        rod = g.rod_length
        limits = g.drive_limits or ((-math.inf, math.inf),) * 6
        c = (
            g.ring_radius,
            rod,
            g.min_carriage_gap,
            -2.0 * rod if cone is None else rod * math.cos(cone),
            g.platform_side * g.platform_side,
            *(v for xy in g.vertices_local for v in xy),
            *(v for lohi in limits for v in lohi),
        )
        object.__setattr__(g, "_c_constants", c)
    return c


def inverse(
    geometry: Geometry, pose: Pose, reference: Sequence[float] | None = None
) -> tuple[float, float, float, float, float, float]:
    """Drive angles (rad, order drive_a1, drive_b1, ..., drive_b3) putting the platform at ``pose``.

    Each angle is unwrapped to within pi of ``reference`` (6 angles; home when ``None``). Raises
    :class:`UnreachableError` naming the vertex and the constraint (height, circle intersection,
    joint cone, carriage gap, carriage order, drive limits), and ``ValueError`` on malformed input.
    Uses the compiled fast path when available; :func:`inverse_py` is the reference.
    """
    if _fast is not None and type(pose) is Pose:
        q = _fast.inverse(
            c_constants(geometry),
            pose.position,
            pose.quaternion,
            geometry.home_angles if reference is None else reference,
        )
        if q is not None:
            return q
    return inverse_py(geometry, pose, reference)


def inverse_py(
    geometry: Geometry, pose: Pose, reference: Sequence[float] | None = None
) -> tuple[float, float, float, float, float, float]:
    """Pure-Python :func:`inverse` (the reference implementation; also what raises the errors)."""
    if not isinstance(pose, Pose):
        raise TypeError(f"pose must be a hexa_kinematics.Pose, got {type(pose).__name__}")
    ref = _reference(geometry, reference)
    px, py, pz = pose.position
    qx, qy, qz, qw = pose.quaternion
    # First two columns and the third column (platform normal) of Rot.
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    r10 = 2.0 * (qx * qy + qw * qz)
    r20 = 2.0 * (qx * qz - qw * qy)
    r01 = 2.0 * (qx * qy - qw * qz)
    r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
    r21 = 2.0 * (qy * qz + qw * qx)
    n0 = 2.0 * (qx * qz + qw * qy)
    n1 = 2.0 * (qy * qz - qw * qx)
    n2 = 1.0 - 2.0 * (qx * qx + qy * qy)
    R, rod, rod2, R2, two_r, cone_min, verts = _constants(geometry)
    out: list[float] = []
    append = out.append
    atan2 = math.atan2
    sqrt = math.sqrt
    i = 0
    for cx, cy in verts:
        i += 1
        x = px + r00 * cx + r01 * cy
        y = py + r10 * cx + r11 * cy
        z = pz + r20 * cx + r21 * cy
        d2 = x * x + y * y
        if not 0.0 < z < rod or d2 < 1e-24:
            _raise_height(geometry, i, z, d2)
        d = sqrt(d2)
        cg = (R2 + d2 - rod2 + z * z) / (two_r * d)
        if not -1.0 < cg < 1.0:
            rho = sqrt(rod2 - z * z)
            raise UnreachableError(
                "circle intersection",
                f"|cos gamma| = {abs(cg):.6g} >= 1: the rods' reach circle (radius {rho:.6g} m) "
                f"misses the ring (R = {R:.6g} m) at distance d = {d:.6g} m",
                vertex=i,
            )
        sg = sqrt(1.0 - cg * cg)
        # cos/sin of (beta +- gamma), scaled by d.
        ca = x * cg - y * sg
        sa = y * cg + x * sg
        cb = x * cg + y * sg
        sb = y * cg - x * sg
        # Joint cones: carriage joint (rod vs vertical) and platform joint ((C - A) . n >= l cos).
        k = R / d
        base_dot = x * n0 + y * n1 + z * n2
        if (
            z < cone_min
            or base_dot - k * (ca * n0 + sa * n1) < cone_min
            or base_dot - k * (cb * n0 + sb * n1) < cone_min
        ):
            _raise_cone(
                geometry,
                i,
                z,
                base_dot - k * (ca * n0 + sa * n1),
                base_dot - k * (cb * n0 + sb * n1),
            )
        qa = atan2(sa, ca)
        dq = ref[2 * i - 2] - qa
        if not -PI <= dq < PI:
            qa += TAU * round(dq / TAU)
        append(qa)
        qb = atan2(sb, cb)
        dq = ref[2 * i - 1] - qb
        if not -PI <= dq < PI:
            qb += TAU * round(dq / TAU)
        append(qb)
    check_angles(geometry, out)
    return (out[0], out[1], out[2], out[3], out[4], out[5])


def _as_batch(name: str, a: npt.ArrayLike, width: int) -> FloatArray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"{name} must have shape (N, {width}), got {arr.shape}")
    return arr


def inverse_batch(
    geometry: Geometry,
    positions: npt.ArrayLike,
    quaternions: npt.ArrayLike,
    reference: npt.ArrayLike | None = None,
    *,
    continuous: bool = False,
    chunk: int = 16384,
) -> tuple[FloatArray, BoolArray]:
    """Vectorised :func:`inverse` for ``N`` poses.

    ``positions`` (N, 3) in metres and ``quaternions`` (N, 4) as (x, y, z, w). Returns
    ``(angles (N, 6), valid (N,))``. A row that is malformed (NaN, inf, zero or non-unit quaternion)
    or breaks any constraint is marked invalid and its angles are NaN; nothing is raised for rows.
    Angles are unwrapped next to ``reference`` ((6,) or (N, 6); home when ``None``). With
    ``continuous=True`` the rows are a path: each valid row is unwrapped next to the previous valid
    row (the first next to ``reference``), so a multi-turn yaw sweep gives continuous angles.
    """
    P = _as_batch("positions", positions, 3)
    Q = _as_batch("quaternions", quaternions, 4)
    if P.shape[0] != Q.shape[0]:
        raise ValueError(f"positions has {P.shape[0]} rows but quaternions has {Q.shape[0]}")
    n = P.shape[0]
    if reference is None:
        ref = np.asarray(geometry.home_angles, dtype=np.float64)
    else:
        ref = np.asarray(reference, dtype=np.float64)
        if ref.shape not in ((6,), (n, 6)):
            raise ValueError(f"reference must have shape (6,) or ({n}, 6), got {ref.shape}")
        if not np.all(np.isfinite(ref)):
            raise ValueError("reference must be finite")
    angles = np.empty((n, 6), dtype=np.float64)
    valid = np.empty(n, dtype=np.bool_)
    if _fast is not None:
        # A vectorised C loop over blocks of rows, the same code as inverse() (the same bits):
        # no temporaries, no copies of contiguous float64 input, NaN for invalid rows, GIL
        # released.
        _fast.inverse_batch(
            c_constants(geometry),
            np.ascontiguousarray(P),
            np.ascontiguousarray(Q),
            np.ascontiguousarray(ref),
            angles,
            valid.view(np.uint8),
        )
    else:
        for s in range(0, n, chunk):
            e = min(n, s + chunk)
            r = ref if ref.ndim == 1 else ref[s:e]
            angles[s:e], valid[s:e] = _inverse_chunk(geometry, P[s:e], Q[s:e], r)
        angles[~valid] = np.nan
    if continuous and n > 1:
        idx = np.flatnonzero(valid)
        if idx.size > 1:
            seq = angles[idx]
            step = np.diff(seq, axis=0)
            step -= TAU * np.round(step / TAU)
            seq[1:] = seq[0] + np.cumsum(step, axis=0)
            angles[idx] = seq
    return angles, valid


def _inverse_chunk(
    g: Geometry, P: FloatArray, Q: FloatArray, ref: FloatArray
) -> tuple[FloatArray, BoolArray]:
    # Work on contiguous (component, row) arrays: strided column views are ~2x slower.
    n = P.shape[0]
    R = g.ring_radius
    rod = g.rod_length
    # Copies (also for one row, where .T of a contiguous row is already contiguous): the caller's
    # arrays are never written to.
    px, py, pz = np.array(P.T, order="C", copy=True)
    qx, qy, qz, qw = np.array(Q.T, order="C", copy=True)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        norm = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        valid = np.isfinite(px + py + pz) & (np.abs(norm - 1.0) <= 1e-2)
        inv = 1.0 / norm
        qx *= inv
        qy *= inv
        qz *= inv
        qw *= inv
        x2, y2, z2 = qx * qx, qy * qy, qz * qz
        xy, xz, yz = qx * qy, qx * qz, qy * qz
        wx, wy, wz = qw * qx, qw * qy, qw * qz
        r00 = 1.0 - 2.0 * (y2 + z2)
        r10 = 2.0 * (xy + wz)
        r20 = 2.0 * (xz - wy)
        r01 = 2.0 * (xy - wz)
        r11 = 1.0 - 2.0 * (x2 + z2)
        r21 = 2.0 * (yz + wx)
        n0 = 2.0 * (xz + wy)
        n1 = 2.0 * (yz - wx)
        n2 = 1.0 - 2.0 * (x2 + y2)
        cone = g.joint_cone_limit
        cone_min = -2.0 * rod if cone is None else rod * math.cos(cone)
        raw = np.empty((6, n), dtype=np.float64)
        c0 = R * R - rod * rod
        for i, (cx, cy) in enumerate(g.vertices_local):
            x = px + r00 * cx + r01 * cy
            y = py + r10 * cx + r11 * cy
            z = pz + r20 * cx + r21 * cy
            d2 = x * x + y * y
            inv_d = 1.0 / np.sqrt(d2)
            cg = (c0 + d2 + z * z) * inv_d * (0.5 / R)
            valid &= (z > 0.0) & (z < rod) & (d2 >= 1e-24) & (np.abs(cg) < 1.0) & (z >= cone_min)
            sg = np.sqrt(1.0 - cg * cg)
            xc, ys, yc, xs = x * cg, y * sg, y * cg, x * sg
            ca = xc - ys
            sa = yc + xs
            cb = xc + ys
            sb = yc - xs
            k = R * inv_d
            base_dot = x * n0 + y * n1 + z * n2
            valid &= base_dot - k * (ca * n0 + sa * n1) >= cone_min
            valid &= base_dot - k * (cb * n0 + sb * n1) >= cone_min
            np.arctan2(sa, ca, out=raw[2 * i])
            np.arctan2(sb, cb, out=raw[2 * i + 1])
        # Gaps, order and limits: steps between raw angles (in (-pi, pi]) mod 2 pi equal the steps
        # of the unwrapped angles.
        steps = raw[list(CYCLIC_ORDER[1:]) + [CYCLIC_ORDER[0]]] - raw[list(CYCLIC_ORDER)]
        steps += TAU * (steps < 0.0)
        valid &= (steps >= g.min_carriage_gap).all(axis=0)
        valid &= np.abs(steps.sum(axis=0) - TAU) <= 1e-6
        out = raw.T
        out += TAU * np.round((ref - out) * (1.0 / TAU))
        if g.drive_limits is not None:
            lim = np.asarray(g.drive_limits, dtype=np.float64)
            valid &= ((out >= lim[:, 0]) & (out <= lim[:, 1])).all(axis=1)
    return out, valid


def _angles_ok(g: Geometry, q: FloatArray) -> BoolArray:
    """Vectorised :func:`check_angles`: True where gap, order and drive limits hold."""
    ordered = q[:, CYCLIC_ORDER]
    with np.errstate(invalid="ignore"):
        gaps = (np.roll(ordered, -1, axis=1) - ordered) % TAU
        ok = (gaps >= g.min_carriage_gap).all(axis=1)
        ok &= np.abs(gaps.sum(axis=1) - TAU) <= 1e-6
        if g.drive_limits is not None:
            lim = np.asarray(g.drive_limits, dtype=np.float64)
            ok &= ((q >= lim[:, 0]) & (q <= lim[:, 1])).all(axis=1)
    return np.asarray(ok, dtype=np.bool_)
