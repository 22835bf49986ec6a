"""Numerical forward kinematics (docs/mechanism.md).

For each carriage pair ``i``: ``Ni = (Ai + Bi) / 2``, ``hi = |Ai Bi| / 2``,
``ri = sqrt(l^2 - hi^2)`` and ``Ci = Ni + ri (cos phi_i ei + sin phi_i z)``, with ``ei = ui x z``
the horizontal unit normal of ``Ai Bi`` (``ui`` = unit vector from ``Bi`` to ``Ai``; at home
``ei`` points from the ring centre towards the vertex). The unknowns ``phi_1..3`` solve
``|Ci - Cj|^2 = a^2`` for the three sides.

:func:`forward` tracks one assembly mode by Newton's method warm-started from a seed pose
(pure-Python float math); :func:`forward_all` finds every real assembly mode above the base by a
one-dimensional sweep over ``phi_1`` with the two other angles in closed form, then polishes each
root with Newton.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from .errors import UnreachableError
from .geometry import Geometry
from .inverse import c_constants
from .native import fast as _fast
from .pose import Pose, quaternion_from_matrix

#: Newton stops once the largest angle step is below this (rad): quadratic convergence leaves
#: an error of order the step squared, far below double precision.
STEP_TOLERANCE = 1e-12
#: Below this step (rad) Newton also stops when a step no longer halves the previous one: it
#: has reached the rounding floor of the equations (steps of ~1e-15 that do not shrink). Small,
#: so that slow (linear) convergence near a singular pose is not taken for the floor.
NOISE_FLOOR_STEP = 1e-9

Pair = tuple[float, float, float, float, float]  # Nx, Ny, ex, ey, r


def _check_angles_input(angles: Sequence[float]) -> tuple[float, ...]:
    try:
        a1, b1, a2, b2, a3, b3 = angles
        q = (float(a1), float(b1), float(a2), float(b2), float(a3), float(b3))
    except (TypeError, ValueError):
        raise ValueError(f"angles must be 6 drive angles (rad), got {angles!r}") from None
    t = q[0] + q[1] + q[2] + q[3] + q[4] + q[5]
    if t - t != 0.0:
        raise ValueError(f"angles must be finite, got {q}")
    return q


def _pairs(g: Geometry, q: Sequence[float]) -> tuple[Pair, Pair, Pair]:
    """Midpoint, horizontal normal and circle radius of each carriage pair.

    With ``m = (qa + qb) / 2`` and ``s = (qa - qb) / 2``: ``N = R cos s (cos m, sin m)``,
    ``h = R |sin s|`` and ``e = sign(sin s) (cos m, sin m)``.
    """
    R = g.ring_radius
    rod2 = g.rod_length * g.rod_length
    cos, sin, sqrt = math.cos, math.sin, math.sqrt
    out = []
    for i in (0, 2, 4):
        qa = q[i]
        qb = q[i + 1]
        m = 0.5 * (qa + qb)
        s = 0.5 * (qa - qb)
        cm, sm, cs, ss = cos(m), sin(m), cos(s), sin(s)
        h2 = R * R * ss * ss
        if h2 >= rod2 or h2 < 1e-24:
            _raise_pair(g, i // 2 + 1, h2)
        k = R * cs
        if ss < 0.0:
            cm, sm = -cm, -sm
            k = -k
        out.append((k * cm, k * sm, cm, sm, sqrt(rod2 - h2)))
    return out[0], out[1], out[2]


def _raise_pair(g: Geometry, vertex: int, h2: float) -> None:
    if h2 < 1e-24:
        raise UnreachableError("carriage gap", "both carriages at the same place", vertex=vertex)
    raise UnreachableError(
        "rod reach",
        f"carriages {2 * math.sqrt(h2):.6g} m apart, more than two rods "
        f"(2 l = {2 * g.rod_length:.6g} m)",
        vertex=vertex,
    )


def _phis_from_pose(pairs: tuple[Pair, Pair, Pair], g: Geometry, seed: Pose) -> list[float]:
    """Angles phi_i of the seed pose's vertices about each pair's axis."""
    px, py, pz = seed.position
    qx, qy, qz, qw = seed.quaternion
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    r10 = 2.0 * (qx * qy + qw * qz)
    r20 = 2.0 * (qx * qz - qw * qy)
    r01 = 2.0 * (qx * qy - qw * qz)
    r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
    r21 = 2.0 * (qy * qz + qw * qx)
    atan2 = math.atan2
    out = []
    for (nx, ny, ex, ey, _r), (cx, cy) in zip(pairs, g.vertices_local):  # noqa: B905 - both 3
        x = px + r00 * cx + r01 * cy - nx
        y = py + r10 * cx + r11 * cy - ny
        out.append(atan2(pz + r20 * cx + r21 * cy, x * ex + y * ey))
    return out


def _newton(
    pairs: tuple[Pair, Pair, Pair],
    a2: float,
    phis: Sequence[float],
    max_iter: int = 40,
    tol: float = STEP_TOLERANCE,
) -> tuple[float, float, float] | None:
    """Solve |Ci - Cj|^2 = a^2 for (phi1, phi2, phi3) from a start; ``None`` if it fails.

    Stops after a step smaller than ``tol``, or below :data:`NOISE_FLOOR_STEP` once a step no
    longer halves (rounding floor). Newton converges quadratically, so the error left after a
    step ``d`` is of order ``d^2``.
    """
    sol = _newton_vertices(pairs, a2, phis[0], phis[1], phis[2], max_iter, tol)
    return None if sol is None else (sol[0], sol[1], sol[2])


def _newton_vertices(
    pairs: tuple[Pair, Pair, Pair],
    a2: float,
    p1: float,
    p2: float,
    p3: float,
    max_iter: int,
    tol: float,
) -> tuple[float, ...] | None:
    """Newton on (phi1, phi2, phi3); returns (phi1, phi2, phi3, x1, y1, z1, x2, ..., z3)."""
    (n1x, n1y, e1x, e1y, r1), (n2x, n2y, e2x, e2y, r2), (n3x, n3y, e3x, e3y, r3) = pairs
    cos, sin = math.cos, math.sin
    prev = math.inf
    for _ in range(max_iter):
        c1, s1, c2, s2, c3, s3 = cos(p1), sin(p1), cos(p2), sin(p2), cos(p3), sin(p3)
        rc1, rc2, rc3 = r1 * c1, r2 * c2, r3 * c3
        rs1, rs2, rs3 = r1 * s1, r2 * s2, r3 * s3
        x1, y1 = n1x + rc1 * e1x, n1y + rc1 * e1y
        x2, y2 = n2x + rc2 * e2x, n2y + rc2 * e2y
        x3, y3 = n3x + rc3 * e3x, n3y + rc3 * e3y
        # dC/dphi = r (-sin e + cos z) = (-rs ex, -rs ey, rc)
        t1x, t1y = -rs1 * e1x, -rs1 * e1y
        t2x, t2y = -rs2 * e2x, -rs2 * e2y
        t3x, t3y = -rs3 * e3x, -rs3 * e3y
        dx, dy, dz = x1 - x2, y1 - y2, rs1 - rs2  # C1 - C2
        f0 = dx * dx + dy * dy + dz * dz - a2
        a0 = dx * t1x + dy * t1y + dz * rc1
        b0 = -(dx * t2x + dy * t2y + dz * rc2)
        dx, dy, dz = x2 - x3, y2 - y3, rs2 - rs3  # C2 - C3
        f1 = dx * dx + dy * dy + dz * dz - a2
        a1 = dx * t2x + dy * t2y + dz * rc2
        b1 = -(dx * t3x + dy * t3y + dz * rc3)
        dx, dy, dz = x3 - x1, y3 - y1, rs3 - rs1  # C3 - C1
        f2 = dx * dx + dy * dy + dz * dz - a2
        a2_ = dx * t3x + dy * t3y + dz * rc3
        b2 = -(dx * t1x + dy * t1y + dz * rc1)
        # (J / 2) = [[a0, b0, 0], [0, a1, b1], [b2, 0, a2_]];  J delta = -f  (Cramer's rule)
        det = 2.0 * (a0 * a1 * a2_ + b0 * b1 * b2)
        if det == 0.0 or det != det:
            return None
        d1 = (b0 * (f1 * a2_ - b1 * f2) - f0 * a1 * a2_) / det
        d2 = (a0 * (b1 * f2 - f1 * a2_) - f0 * b1 * b2) / det
        d3 = (f0 * a1 * b2 - a0 * a1 * f2 - b0 * b2 * f1) / det
        big = max(abs(d1), abs(d2), abs(d3))
        if big < tol or (big < NOISE_FLOOR_STEP and big > 0.5 * prev):
            # Apply the last, tiny step to the vertices to first order (error ~ r d^2).
            return (
                p1 + d1,
                p2 + d2,
                p3 + d3,
                x1 + d1 * t1x,
                y1 + d1 * t1y,
                rs1 + d1 * rc1,
                x2 + d2 * t2x,
                y2 + d2 * t2y,
                rs2 + d2 * rc2,
                x3 + d3 * t3x,
                y3 + d3 * t3y,
                rs3 + d3 * rc3,
            )
        prev = big
        if big > 0.5:  # damp huge steps: far from a root the linear model is poor
            k = 0.5 / big
            d1, d2, d3 = d1 * k, d2 * k, d3 * k
        p1 += d1
        p2 += d2
        p3 += d3
    return None


def _vertices(
    pairs: tuple[Pair, Pair, Pair], phis: Sequence[float] | npt.NDArray[np.float64]
) -> tuple[tuple[float, float, float], ...]:
    out = []
    for (nx, ny, ex, ey, r), p in zip(pairs, phis, strict=True):
        rc = r * math.cos(p)
        out.append((nx + rc * ex, ny + rc * ey, r * math.sin(p)))
    return tuple(out)


def _residual(pairs: tuple[Pair, Pair, Pair], a2: float, phis: Sequence[float]) -> float:
    c = _vertices(pairs, phis)
    worst = 0.0
    for i, j in ((0, 1), (1, 2), (2, 0)):
        d = sum((c[i][k] - c[j][k]) ** 2 for k in range(3)) - a2
        worst = max(worst, abs(d))
    return worst


def pose_from_vertices(c1: Sequence[float], c2: Sequence[float], c3: Sequence[float]) -> Pose:
    """Platform pose from its three vertices (base frame): origin at the centroid, +y towards C1,
    z along ``(C2 - C1) x (C3 - C1)``."""
    return _pose_from_xyz(c1[0], c1[1], c1[2], c2[0], c2[1], c2[2], c3[0], c3[1], c3[2])


def _pose_from_xyz(
    x1: float,
    y1: float,
    z1: float,
    x2: float,
    y2: float,
    z2: float,
    x3: float,
    y3: float,
    z3: float,
) -> Pose:
    px = (x1 + x2 + x3) * (1.0 / 3.0)
    py = (y1 + y2 + y3) * (1.0 / 3.0)
    pz = (z1 + z2 + z3) * (1.0 / 3.0)
    yx, yy, yz = x1 - px, y1 - py, z1 - pz
    k = 1.0 / math.sqrt(yx * yx + yy * yy + yz * yz)
    yx, yy, yz = yx * k, yy * k, yz * k
    ux, uy, uz = x2 - x1, y2 - y1, z2 - z1
    vx, vy, vz = x3 - x1, y3 - y1, z3 - z1
    zx, zy, zz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    k = 1.0 / math.sqrt(zx * zx + zy * zy + zz * zz)
    zx, zy, zz = zx * k, zy * k, zz * k
    # x = y cross z; the rotation matrix has the platform axes x, y, z as its columns.
    xx, xy, xz = yy * zz - yz * zy, yz * zx - yx * zz, yx * zy - yy * zx
    tr = xx + yy + zz
    if tr > 0.0:  # the usual case (|rotation| < 180 deg about any axis): Shepperd, w largest
        s = 2.0 * math.sqrt(tr + 1.0)
        k = 1.0 / s
        return Pose._trusted((px, py, pz), ((yz - zy) * k, (zx - xz) * k, (xy - yx) * k, 0.25 * s))
    return Pose._trusted(
        (px, py, pz), quaternion_from_matrix(((xx, yx, zx), (xy, yy, zy), (xz, yz, zz)))
    )


def forward(geometry: Geometry, angles: Sequence[float], seed: Pose | None = None) -> Pose:
    """Platform pose for six drive angles (rad), on the assembly mode nearest ``seed``.

    Newton's method on ``phi_1..3`` starts from the seed pose; a controller tracks one branch by
    passing its previous solution. Without a seed it starts from home turned by the drives' mean
    offset from home (the working mode that a yaw turn of home reaches). If Newton does not
    converge to a mode above the base, every mode is computed (:func:`forward_all`) and the nearest
    to the seed is returned. Raises :class:`UnreachableError` when no assembly exists,
    ``ValueError`` on malformed angles. Uses the compiled fast path when available;
    :func:`forward_py` is the reference.
    """
    if _fast is not None:
        start = seed
        if seed is None:
            try:
                start = _home_like_seed(geometry, angles)
            except (TypeError, ValueError):
                start = None  # malformed angles: the Python path says why
        if type(start) is Pose:
            r = _fast.forward(c_constants(geometry), angles, start.position, start.quaternion)
            if r is not None:
                return Pose._trusted((r[0], r[1], r[2]), (r[3], r[4], r[5], r[6]))
    return forward_py(geometry, angles, seed)


def forward_py(geometry: Geometry, angles: Sequence[float], seed: Pose | None = None) -> Pose:
    """Pure-Python :func:`forward` (the reference implementation)."""
    q = _check_angles_input(angles)
    g = geometry
    pairs = _pairs(g, q)
    if seed is None:
        seed = _home_like_seed(g, q)
    elif not isinstance(seed, Pose):
        raise TypeError(f"seed must be a hexa_kinematics.Pose or None, got {type(seed).__name__}")
    a2 = g.platform_side * g.platform_side
    p1, p2, p3 = _phis_from_pose(pairs, g, seed)
    sol = _newton_vertices(pairs, a2, p1, p2, p3, 40, STEP_TOLERANCE)
    if sol is not None and sol[5] > 0.0 and sol[8] > 0.0 and sol[11] > 0.0:
        return _pose_from_xyz(*sol[3:])
    modes = forward_all(g, q)
    if not modes:
        raise UnreachableError("assembly", "no assembly mode above the base for these angles")
    return min(modes, key=lambda m: _pose_gap(m, seed, g.platform_radius))


def _home_like_seed(g: Geometry, q: Sequence[float]) -> Pose:
    """Home pose turned by the mean drive offset from home (a yaw turn shifts all six equally)."""
    sx = sy = 0.0
    for v, h in zip(q, g.home_angles, strict=True):
        sx += math.cos(v - h)
        sy += math.sin(v - h)
    yaw = math.atan2(sy, sx)
    return Pose._trusted(
        (0.0, 0.0, g.home_height), (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))
    )


def _pose_gap(a: Pose, b: Pose, length: float) -> float:
    t, r = a.distance(b)
    return t + length * r


def forward_all(geometry: Geometry, angles: Sequence[float], samples: int = 720) -> list[Pose]:
    """Every real assembly mode above the base (all vertices at ``z > 0``) for six drive angles.

    ``phi_1`` is swept over ``(0, pi)`` at ``samples`` points; for each, ``phi_2`` and ``phi_3``
    follow in closed form from ``|C1 - C2| = a`` and ``|C1 - C3| = a`` (two branches each), and the
    sign changes of ``|C2 - C3|^2 - a^2`` on the four branch combinations, including where two
    branches meet, bracket the roots, which Newton then polishes. Modes are returned sorted by
    height, highest first. Raises ``ValueError`` on malformed angles.
    """
    q = _check_angles_input(angles)
    g = geometry
    pairs = _pairs(g, q)
    a2 = g.platform_side * g.platform_side
    (n1x, n1y, e1x, e1y, r1) = pairs[0]
    phi1 = np.linspace(0.0, math.pi, samples + 2)[1:-1]
    c1 = np.cos(phi1) * r1
    C1 = np.stack([n1x + c1 * e1x, n1y + c1 * e1y, np.sin(phi1) * r1])  # (3, M)

    def branches(pair: Pair) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """phi_j with |C1 - Cj|^2 = a^2, i.e. alpha cos + beta sin = gamma (two roots, if any)."""
        nx, ny, ex, ey, r = pair
        dx = nx - C1[0]
        dy = ny - C1[1]
        dz = -C1[2]
        # |d + r(cos e + sin z)|^2 = a^2 -> 2 r (d.e) cos + 2 r dz sin = a^2 - |d|^2 - r^2
        alpha = 2.0 * r * (dx * ex + dy * ey)
        beta = 2.0 * r * dz
        gamma = a2 - (dx * dx + dy * dy + dz * dz) - r * r
        rr = np.hypot(alpha, beta)
        with np.errstate(invalid="ignore", divide="ignore"):
            ok = rr > np.abs(gamma)
            base = np.arctan2(beta, alpha)
            off = np.arccos(np.clip(gamma / rr, -1.0, 1.0))
        return np.stack([base + off, base - off]), ok, rr

    phi2, ok2, _ = branches(pairs[1])
    phi3, ok3, _ = branches(pairs[2])
    (n2x, n2y, e2x, e2y, r2) = pairs[1]
    (n3x, n3y, e3x, e3y, r3) = pairs[2]
    c2 = np.cos(phi2) * r2
    C2 = np.stack([n2x + c2 * e2x, n2y + c2 * e2y, np.sin(phi2) * r2])  # (3, 2, M)
    c3 = np.cos(phi3) * r3
    C3 = np.stack([n3x + c3 * e3x, n3y + c3 * e3y, np.sin(phi3) * r3])
    # f[s2, s3, m] = |C2 - C3|^2 - a^2
    diff = C2[:, :, None, :] - C3[:, None, :, :]
    f = np.einsum("ijkm,ijkm->jkm", diff, diff) - a2
    ok = ok2[None, None, :] & ok3[None, None, :]
    seeds: list[tuple[float, float, float]] = []

    def add(m: int, s2: int, s3: int) -> None:
        seeds.append((float(phi1[m]), float(phi2[s2, m]), float(phi3[s3, m])))

    for s2 in range(2):
        for s3 in range(2):
            fs = f[s2, s3]
            okm = ok[0, 0]
            change = okm[:-1] & okm[1:] & (np.sign(fs[:-1]) != np.sign(fs[1:]))
            for m in np.flatnonzero(change).tolist():
                add(int(m) if abs(fs[m]) < abs(fs[m + 1]) else int(m) + 1, s2, s3)
            # Local minima of |f| close to zero (tangent roots without a sign change).
            af = np.abs(fs)
            lm = okm[1:-1] & (af[1:-1] <= af[:-2]) & (af[1:-1] <= af[2:]) & (af[1:-1] < 1e-4)
            for m in np.flatnonzero(lm).tolist():
                add(int(m) + 1, s2, s3)
    # Where a branch pair ends (its two roots merge), the curves s=0 and s=1 join: a sign change
    # between them at the last valid sample brackets a root on the joining arc.
    okm = ok[0, 0]
    edges = np.flatnonzero(okm & ~np.concatenate([okm[1:], [False]]))
    edges = np.union1d(edges, np.flatnonzero(okm & ~np.concatenate([[False], okm[:-1]])))
    for m in edges.tolist():
        for s3 in range(2):
            if np.sign(f[0, s3, m]) != np.sign(f[1, s3, m]):
                add(m, 0, s3)
                add(m, 1, s3)
        for s2 in range(2):
            if np.sign(f[s2, 0, m]) != np.sign(f[s2, 1, m]):
                add(m, s2, 0)
                add(m, s2, 1)

    roots: list[tuple[float, float, float]] = []
    for s in seeds:
        sol = _newton(pairs, a2, s)
        if sol is None or _residual(pairs, a2, sol) > 1e-14:
            continue
        w = tuple(math.atan2(math.sin(p), math.cos(p)) for p in sol)
        if not all(0.0 < p < math.pi for p in w):
            continue
        if any(max(abs(w[k] - r[k]) for k in range(3)) < 1e-7 for r in roots):
            continue
        roots.append((w[0], w[1], w[2]))
    modes = [pose_from_vertices(*_vertices(pairs, r)) for r in roots]
    modes.sort(key=lambda p: -p.position[2])
    return modes
