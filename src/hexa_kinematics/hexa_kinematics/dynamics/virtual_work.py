"""Inverse dynamics of the closed chain by virtual work (docs/dynamics.md).

The platform's motion is given as its pose, twist ``(v, ω)`` and acceleration ``(a, α)``: ``v`` and
``a`` of the ``hexa_platform`` origin and ``ω``, ``α`` in ``hexa_base`` (m/s, rad/s, m/s², rad/s²).
The result is the six drive torques [N·m] about the ring axis at the drive side (the ``effort``
of the CAN frames and the ROS topics), in drive order drive_a1 ... drive_b3: what the motors must
apply so that the mechanism (carriages, rotors, rods, platform and payload, under gravity) makes
that motion. Friction is not in it (it belongs to the drive, see the plant).

Route (Tsai, "Robot Analysis", ch. 8; Khalil & Guegan 2004): every body's inertia and weight
becomes the force that must act on it; the rods' forces act at their two joints (a rod's kinetic
energy is a constant quadratic form of its end velocities); the carriage-side forces and the
carriages' own inertia load the drives directly; the platform-side forces and the platform's
wrench are carried to the drives through the transposed Jacobian: ``J^T τ' = W``, solved as
``S f = W`` with ``S`` the six rod lines (Plücker columns) and ``τ'_k = R (u_k · t_k) f_k``.

:func:`inverse_dynamics` is one point (the control cycle), :func:`inverse_dynamics_batch` many;
both run the compiled ``hexa_dynamics.c`` when it is built, and :func:`inverse_dynamics_py` (pure
Python float math) is the reference they are held to. All are tested against MuJoCo.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ..errors import UnreachableError
from ..inverse import inverse, inverse_batch
from ..pose import Pose
from . import compiled
from .model import DynamicsModel

__all__ = [
    "drive_motion",
    "gravity_torques",
    "inverse_dynamics",
    "inverse_dynamics_batch",
    "inverse_dynamics_py",
    "platform_motion",
]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
Six = tuple[float, float, float, float, float, float]
_ZERO6: Six = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

#: Pivot below this fraction of the matrix's largest entry: the rod lines are (nearly) dependent,
#: a parallel singularity where no finite torque holds the platform.
SINGULAR_PIVOT = 1e-9


def _six(name: str, value: Sequence[float] | None) -> Six:
    if value is None:
        return _ZERO6
    try:
        a, b, c, d, e, f = (float(x) for x in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 6 numbers, got {value!r}") from None
    s = a + b + c + d + e + f
    if s - s != 0.0:
        raise ValueError(f"{name} must be finite, got {tuple(value)}")
    return (a, b, c, d, e, f)


def _solve6(a: list[list[float]], b: list[float]) -> list[float]:
    """Solve ``a x = b`` (6x6, overwritten) by Gaussian elimination with partial pivoting."""
    scale = max(abs(v) for row in a for v in row)
    for col in range(6):
        piv = col
        best = abs(a[col][col])
        for r in range(col + 1, 6):
            v = abs(a[r][col])
            if v > best:
                best, piv = v, r
        if not best > SINGULAR_PIVOT * scale:
            raise UnreachableError(
                "singularity",
                "the six rods cannot carry a load in every direction here (parallel "
                "singularity): the drive torques would be unbounded",
            )
        if piv != col:
            a[col], a[piv] = a[piv], a[col]
            b[col], b[piv] = b[piv], b[col]
        rc = a[col]
        inv = 1.0 / rc[col]
        bc = b[col]
        for r in range(col + 1, 6):
            row = a[r]
            f = row[col] * inv
            if f != 0.0:
                for j in range(col + 1, 6):
                    row[j] -= f * rc[j]
                b[r] -= f * bc
    x = [0.0] * 6
    for r in range(5, -1, -1):
        row = a[r]
        s = b[r]
        for j in range(r + 1, 6):
            s -= row[j] * x[j]
        x[r] = s / row[r]
    return x


def inverse_dynamics(
    model: DynamicsModel,
    pose: Pose,
    twist: Sequence[float] | None = None,
    accel: Sequence[float] | None = None,
    *,
    angles: Sequence[float] | None = None,
) -> Six:
    """The six drive torques [N·m] for the platform at ``pose`` with ``twist`` and ``accel``.

    ``twist = (vx, vy, vz, wx, wy, wz)``, ``accel = (ax, ay, az, alx, aly, alz)`` (None: zero).
    ``angles`` are the drive angles at ``pose`` when known (else solved by :func:`inverse`).
    Raises :class:`UnreachableError` for an unreachable pose or at a parallel singularity and
    ``ValueError`` for malformed input. Uses the compiled path (``hexa_dynamics.c``) when it is
    built; :func:`inverse_dynamics_py` is the reference.
    """
    tw = _six("twist", twist)
    ac = _six("accel", accel)
    if angles is None:
        inverse(model.geometry, pose)  # the pose must be reachable (raises why not)
    lib = compiled.lib
    if lib is not None:
        out = compiled.ffi.new("double[6]")
        rc = lib.hexa_dyn_inverse(compiled.c_model(model, SINGULAR_PIVOT), pose.position,
                                  pose.quaternion, tw, ac, out)
        if rc == 0:
            return (out[0], out[1], out[2], out[3], out[4], out[5])
    return inverse_dynamics_py(model, pose, tw, ac, angles=angles)


def inverse_dynamics_py(
    model: DynamicsModel,
    pose: Pose,
    twist: Sequence[float] | None = None,
    accel: Sequence[float] | None = None,
    *,
    angles: Sequence[float] | None = None,
) -> Six:
    """Pure-Python :func:`inverse_dynamics`: the reference (and what raises the errors)."""
    vx, vy, vz, wx, wy, wz = _six("twist", twist)
    ax, ay, az, bx, by, bz = _six("accel", accel)
    g = model.geometry
    q = inverse(g, pose) if angles is None else angles
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = pose.rotation_matrix()
    px, py, pz = pose.position
    R = g.ring_radius
    m_aa, m_ac, m_cc = model.rod_mass_matrix
    w_a, w_c = model.rod_gravity_share
    gx, gy, gz = model.inertia.gravity
    inertia_drive = model.drive_inertia
    m_car = model.inertia.carriage_mass

    # Platform + payload: F = m (a_G - g), M_G = I α + ω x I ω, moved to the origin.
    cx0, cy0, cz0 = model.com
    cx = r00 * cx0 + r01 * cy0 + r02 * cz0
    cy = r10 * cx0 + r11 * cy0 + r12 * cz0
    cz = r20 * cx0 + r21 * cy0 + r22 * cz0
    ux, uy, uz = wy * cz - wz * cy, wz * cx - wx * cz, wx * cy - wy * cx  # ω x c
    m = model.mass
    fx = m * (ax + (by * cz - bz * cy) + (wy * uz - wz * uy) - gx)
    fy = m * (ay + (bz * cx - bx * cz) + (wz * ux - wx * uz) - gy)
    fz = m * (az + (bx * cy - by * cx) + (wx * uy - wy * ux) - gz)
    (i00, i01, i02), (i10, i11, i12), (i20, i21, i22) = model.inertia_com
    # I_base = Rot I Rot^T, applied to ω and α through Rot^T.
    lw = (r00 * wx + r10 * wy + r20 * wz, r01 * wx + r11 * wy + r21 * wz,
          r02 * wx + r12 * wy + r22 * wz)
    lb = (r00 * bx + r10 * by + r20 * bz, r01 * bx + r11 * by + r21 * bz,
          r02 * bx + r12 * by + r22 * bz)
    hw = (i00 * lw[0] + i01 * lw[1] + i02 * lw[2], i10 * lw[0] + i11 * lw[1] + i12 * lw[2],
          i20 * lw[0] + i21 * lw[1] + i22 * lw[2])
    hb = (i00 * lb[0] + i01 * lb[1] + i02 * lb[2], i10 * lb[0] + i11 * lb[1] + i12 * lb[2],
          i20 * lb[0] + i21 * lb[1] + i22 * lb[2])
    iwx = r00 * hw[0] + r01 * hw[1] + r02 * hw[2]
    iwy = r10 * hw[0] + r11 * hw[1] + r12 * hw[2]
    iwz = r20 * hw[0] + r21 * hw[1] + r22 * hw[2]
    W = [
        fx,
        fy,
        fz,
        r00 * hb[0] + r01 * hb[1] + r02 * hb[2] + (wy * iwz - wz * iwy) + (cy * fz - cz * fy),
        r10 * hb[0] + r11 * hb[1] + r12 * hb[2] + (wz * iwx - wx * iwz) + (cz * fx - cx * fz),
        r20 * hb[0] + r21 * hb[1] + r22 * hb[2] + (wx * iwy - wy * iwx) + (cx * fy - cy * fx),
    ]
    S: list[list[float]] = [[0.0] * 6 for _ in range(6)]
    Q = [0.0] * 6
    dens = [0.0] * 6
    cos, sin = math.cos, math.sin
    k = 0
    for lx, ly in g.vertices_local:
        ex = r00 * lx + r01 * ly  # arm = C - p
        ey = r10 * lx + r11 * ly
        ez = r20 * lx + r21 * ly
        Cx, Cy, Cz = px + ex, py + ey, pz + ez
        vcx = vx + wy * ez - wz * ey
        vcy = vy + wz * ex - wx * ez
        vcz = vz + wx * ey - wy * ex
        ox, oy, oz = wy * ez - wz * ey, wz * ex - wx * ez, wx * ey - wy * ex  # ω x arm
        acx = ax + (by * ez - bz * ey) + (wy * oz - wz * oy)
        acy = ay + (bz * ex - bx * ez) + (wz * ox - wx * oz)
        acz = az + (bx * ey - by * ex) + (wx * oy - wy * ox)
        fcx = fcy = fcz = 0.0
        for _ in (0, 1):
            qk = q[k]
            c, s = cos(qk), sin(qk)
            rx, ry, rz = Cx - R * c, Cy - R * s, Cz  # rod u = C - A
            den = R * (ry * c - rx * s)  # R u.t
            un = rx * c + ry * s
            qd = (rx * vcx + ry * vcy + rz * vcz) / den
            dx, dy, dz = vcx + R * qd * s, vcy - R * qd * c, vcz  # u' = vC - vA
            qdd = (rx * acx + ry * acy + rz * acz + R * qd * qd * un
                   + dx * dx + dy * dy + dz * dz) / den
            # aA = R qdd t - R qd² n with t = (-s, c, 0), n = (c, s, 0).
            aax = -R * (qdd * s + qd * qd * c)
            aay = R * (qdd * c - qd * qd * s)
            fax = m_aa * aax + m_ac * acx - w_a * gx
            fay = m_aa * aay + m_ac * acy - w_a * gy
            fcx += m_ac * aax + m_cc * acx - w_c * gx
            fcy += m_ac * aay + m_cc * acy - w_c * gy
            fcz += m_cc * acz - w_c * gz
            # Carriage: its inertia about the ring axis and its weight along the tangent.
            Q[k] = inertia_drive * qdd + R * (fay * c - fax * s) - m_car * R * (gy * c - gx * s)
            dens[k] = den
            col = (rx, ry, rz, ey * rz - ez * ry, ez * rx - ex * rz, ex * ry - ey * rx)
            for j in range(6):
                S[j][k] = col[j]
            k += 1
        W[0] += fcx
        W[1] += fcy
        W[2] += fcz
        W[3] += ey * fcz - ez * fcy
        W[4] += ez * fcx - ex * fcz
        W[5] += ex * fcy - ey * fcx
    f = _solve6(S, W)
    return (
        Q[0] + dens[0] * f[0],
        Q[1] + dens[1] * f[1],
        Q[2] + dens[2] * f[2],
        Q[3] + dens[3] * f[3],
        Q[4] + dens[4] * f[4],
        Q[5] + dens[5] * f[5],
    )


def gravity_torques(
    model: DynamicsModel, pose: Pose, *, angles: Sequence[float] | None = None
) -> Six:
    """The torques [N·m] that hold the platform still at ``pose`` against gravity."""
    return inverse_dynamics(model, pose, None, None, angles=angles)


def drive_motion(
    model: DynamicsModel,
    pose: Pose,
    twist: Sequence[float] | None = None,
    accel: Sequence[float] | None = None,
    *,
    angles: Sequence[float] | None = None,
) -> tuple[Six, Six, Six]:
    """Drive angles, rates and accelerations ``(q, q', q'')`` for a platform motion.

    ``q'_k = u·v_C / (R u·t)`` and ``q''_k = (u·a_C + R q'² u·n + |u'|²) / (R u·t)``, from
    differentiating ``|C - A|² = l²`` twice (docs/dynamics.md).
    """
    vx, vy, vz, wx, wy, wz = _six("twist", twist)
    ax, ay, az, bx, by, bz = _six("accel", accel)
    g = model.geometry
    q = tuple(inverse(g, pose) if angles is None else angles)
    rot = np.asarray(pose.rotation_matrix())
    p = np.asarray(pose.position)
    w = np.array([wx, wy, wz])
    R = g.ring_radius
    qd: list[float] = []
    qdd: list[float] = []
    for i, (lx, ly) in enumerate(g.vertices_local):
        arm = rot @ np.array([lx, ly, 0.0])
        vc = np.array([vx, vy, vz]) + np.cross(w, arm)
        acc = np.array([ax, ay, az]) + np.cross([bx, by, bz], arm) + np.cross(w, np.cross(w, arm))
        for k in (2 * i, 2 * i + 1):
            c, s = math.cos(q[k]), math.sin(q[k])
            u = p + arm - R * np.array([c, s, 0.0])
            den = R * float(u @ np.array([-s, c, 0.0]))
            rate = float(u @ vc) / den
            ud = vc - R * rate * np.array([-s, c, 0.0])
            qd.append(rate)
            qdd.append((float(u @ acc) + R * rate * rate * float(u @ np.array([c, s, 0.0]))
                        + float(ud @ ud)) / den)
    return (q, tuple(qd), tuple(qdd))  # type: ignore[return-value]


def platform_motion(
    model: DynamicsModel,
    angles: Sequence[float],
    rates: Sequence[float],
    accels: Sequence[float],
    seed: Pose | None = None,
) -> tuple[Pose, Six, Six]:
    """The platform's pose, twist and acceleration for a drive-space point ``(q, q', q'')``.

    The pose is the forward kinematics on the branch nearest ``seed``; then ``ξ = J⁻¹ q'`` and
    ``ξ' = J⁻¹ (q'' - b)`` with ``b`` the velocity part of :func:`drive_motion`'s ``q''``.
    """
    from ..forward import forward
    from ..jacobian import jacobian

    g = model.geometry
    qd = np.array(_six("rates", rates))
    qdd = np.array(_six("accels", accels))
    pose = forward(g, angles, seed)
    J = jacobian(g, pose, angles)
    if not np.all(np.isfinite(J)):
        raise UnreachableError("singularity", "a drive is at a singularity (rod normal to the "
                               "ring tangent): the platform twist is not defined by the rates")
    xi = np.linalg.solve(J, qd)
    _, _, bias = drive_motion(model, pose, xi.tolist(), None, angles=angles)
    xid = np.linalg.solve(J, qdd - np.array(bias))
    a, b = xi.tolist(), xid.tolist()
    return pose, (a[0], a[1], a[2], a[3], a[4], a[5]), (b[0], b[1], b[2], b[3], b[4], b[5])


def _columns(name: str, a: npt.ArrayLike | None, n: int, width: int) -> FloatArray:
    if a is None:
        return np.zeros((width, n))
    arr = np.asarray(a, dtype=np.float64)
    if arr.shape != (n, width):
        raise ValueError(f"{name} must have shape ({n}, {width}), got {arr.shape}")
    return np.ascontiguousarray(arr.T)


def inverse_dynamics_batch(
    model: DynamicsModel,
    positions: npt.ArrayLike,
    quaternions: npt.ArrayLike,
    twists: npt.ArrayLike | None = None,
    accels: npt.ArrayLike | None = None,
    *,
    angles: npt.ArrayLike | None = None,
) -> tuple[FloatArray, BoolArray]:
    """Vectorised :func:`inverse_dynamics` for ``N`` points.

    ``positions`` (N, 3), ``quaternions`` (N, 4) as (x, y, z, w), ``twists`` and ``accels``
    (N, 6) or None (zero); ``angles`` (N, 6) when known. Returns ``(torques (N, 6), valid (N,))``;
    a row that is unreachable, malformed or singular is invalid and its torques are NaN.
    """
    P = np.asarray(positions, dtype=np.float64)
    Qn = np.asarray(quaternions, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3 or Qn.shape != (P.shape[0], 4):
        raise ValueError(f"positions must be (N, 3) and quaternions (N, 4), got {P.shape} and "
                         f"{Qn.shape}")
    n = P.shape[0]
    T = _columns("twists", twists, n, 6)
    A = _columns("accels", accels, n, 6)
    if angles is None:
        q, valid = inverse_batch(model.geometry, P, Qn)
    else:
        q = np.asarray(angles, dtype=np.float64)
        if q.shape != (n, 6):
            raise ValueError(f"angles must have shape ({n}, 6), got {q.shape}")
        valid = np.asarray(np.isfinite(q).all(axis=1))
    valid = np.asarray(valid & np.isfinite(T).all(axis=0) & np.isfinite(A).all(axis=0))
    if compiled.COMPILED:
        return _batch_c(model, P, Qn, T, A, valid)
    # Not built: the reference, row by row (~30 µs a row; the compiled loop is the batch path)
    out = np.full((n, 6), np.nan)
    for i in np.flatnonzero(valid):
        try:
            out[i] = inverse_dynamics_py(model, Pose(P[i], Qn[i]), T[:, i].tolist(),
                                         A[:, i].tolist(), angles=q[i].tolist())  # fmt: skip
        except ValueError:
            valid[i] = False
    return out, valid


def _batch_c(
    model: DynamicsModel, P: FloatArray, Qn: FloatArray, T: FloatArray, A: FloatArray,
    valid: BoolArray,
) -> tuple[FloatArray, BoolArray]:
    ffi = compiled.ffi
    n = P.shape[0]
    Pc, Qc = np.ascontiguousarray(P), np.ascontiguousarray(Qn)
    Tc, Ac = np.ascontiguousarray(T.T), np.ascontiguousarray(A.T)
    tau = np.empty((n, 6))
    ok = valid.astype(np.uint8)
    compiled.lib.hexa_dyn_inverse_batch(
        compiled.c_model(model, SINGULAR_PIVOT), n,
        ffi.from_buffer("double[]", Pc), ffi.from_buffer("double[]", Qc),
        ffi.from_buffer("double[]", Tc), ffi.from_buffer("double[]", Ac),
        ffi.from_buffer("double[]", tau),
        ffi.from_buffer("unsigned char[]", ok),
    )
    return tau, ok.view(np.bool_)
