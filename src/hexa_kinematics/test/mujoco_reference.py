"""Test oracle: the closed chain's inverse dynamics computed by MuJoCo (docs/dynamics.md).

From the MJCF that ``mjcf_from_model`` writes, MuJoCo gives the tree's mass matrix and bias
forces (``mj_rne``: recursive Newton–Euler, gravity and Coriolis included) and the loop-closure
Jacobians (the connect equalities, ``efc_J``, and ``mj_jacDot``). This module only states the
closed chain in those terms:

- position: the platform's pose, the carriages' hinges and the rods' balls set, then MuJoCo's
  constraint residual ``efc_pos`` must be zero;
- velocity and acceleration of every joint from the platform's: ``J_c qvel = 0`` and
  ``J_c qacc = -J̇_c qvel``, with each rod's spin about its own axis held at zero;
- torques: ``M qacc + c = E τ + J_cᵀ λ`` solved for the six hinge torques ``τ`` and the loop
  forces ``λ``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from hexa_kinematics import JOINT_NAMES, Pose, inverse
from hexa_kinematics.dynamics import DynamicsModel
from hexa_kinematics.dynamics.mjcf import mjcf_from_model, rod_frames


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty(4)
    mujoco.mju_mulQuat(out, a, b)
    return out


def _quat_z_to(d: np.ndarray) -> np.ndarray:
    out = np.empty(4)
    mujoco.mju_quatZ2Vec(out, d)
    return out


class MujocoReference:
    """The mechanism in MuJoCo, and its inverse dynamics as the closed chain."""

    def __init__(self, model: DynamicsModel) -> None:
        self.model = model
        self.xml = mjcf_from_model(model)
        self.m = mujoco.MjModel.from_xml_string(self.xml)
        self.m.opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
        self.d = mujoco.MjData(self.m)
        self.frames = rod_frames(model)
        m = self.m
        self.hinge_dof = [int(m.jnt_dofadr[m.joint(n).id]) for n in JOINT_NAMES]
        self.ball_dof = [int(m.jnt_dofadr[m.joint(f"rod_{n}").id]) for n in JOINT_NAMES]
        self.ball_qpos = [int(m.jnt_qposadr[m.joint(f"rod_{n}").id]) for n in JOINT_NAMES]
        self.hinge_qpos = [int(m.jnt_qposadr[m.joint(n).id]) for n in JOINT_NAMES]
        fj = m.joint("platform").id
        self.free_dof = int(m.jnt_dofadr[fj])
        self.free_qpos = int(m.jnt_qposadr[fj])
        self.rod_body = [m.body(f"rod_{n}").id for n in JOINT_NAMES]
        self.platform_body = m.body("platform").id
        self.tip_site = [m.site(f"tip_{n}").id for n in JOINT_NAMES]
        self.eq_rows = 3 * len(JOINT_NAMES)

    # ------------------------------------------------------------------ state
    def set_pose(self, pose: Pose, angles: Sequence[float] | None = None) -> float:
        """Put the chain at ``pose`` (carriages from the IK); the constraint residual [m]."""
        g = self.model.geometry
        q = inverse(g, pose) if angles is None else angles
        d, m = self.d, self.m
        x, y, z, w = pose.quaternion
        d.qpos[self.free_qpos:self.free_qpos + 3] = pose.position
        d.qpos[self.free_qpos + 3:self.free_qpos + 7] = (w, x, y, z)
        rot = np.asarray(pose.rotation_matrix())
        for k, (q0, quat0) in enumerate(self.frames):
            d.qpos[self.hinge_qpos[k]] = q[k] - q0
            lx, ly = g.vertices_local[k // 2]
            c = np.asarray(pose.position) + rot @ np.array([lx, ly, 0.0])
            a = g.ring_radius * np.array([math.cos(q[k]), math.sin(q[k]), 0.0])
            dw = (c - a) / g.rod_length
            cz, sz = math.cos(q[k]), math.sin(q[k])
            dc = np.array([cz * dw[0] + sz * dw[1], -sz * dw[0] + cz * dw[1], dw[2]])
            # The rod body's orientation in the carriage frame is quat0 * ball.
            inv0 = np.array([quat0[0], -quat0[1], -quat0[2], -quat0[3]])
            db = np.empty(3)
            mujoco.mju_rotVecQuat(db, dc, inv0)
            d.qpos[self.ball_qpos[k]:self.ball_qpos[k] + 4] = _quat_z_to(db)
        d.qvel[:] = 0.0
        d.qacc[:] = 0.0
        mujoco.mj_forward(m, d)
        return float(np.abs(d.efc_pos[:self.eq_rows]).max())

    def _constraint_jacobian(self) -> np.ndarray:
        return np.array(self.d.efc_J[:self.eq_rows * self.m.nv]).reshape(self.eq_rows, self.m.nv)

    def _solve_dependent(self, platform: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        """All joint rates (or accelerations) from the platform's 6, with rod spins zero."""
        nv = self.m.nv
        Jc = self._constraint_jacobian()
        fd = self.free_dof
        free = list(range(fd, fd + 6))
        dep = [i for i in range(nv) if i not in free]
        rows = [Jc[:, dep]]
        b = [rhs - Jc[:, free] @ platform]
        for bd in self.ball_dof:
            spin = np.zeros((1, len(dep)))
            spin[0, dep.index(bd + 2)] = 1.0  # the rod's local z: its own axis
            rows.append(spin)
            b.append(np.zeros(1))
        x = np.linalg.solve(np.vstack(rows), np.concatenate(b))
        out = np.zeros(nv)
        out[free] = platform
        out[dep] = x
        return out

    def _jdot_qvel(self) -> np.ndarray:
        """``J̇_c qvel`` of the loop closures (point jacobians' derivatives)."""
        m, d = self.m, self.d
        out = np.zeros(self.eq_rows)
        jp1, jr1 = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        jp2, jr2 = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        for k in range(len(JOINT_NAMES)):
            point = d.site_xpos[self.tip_site[k]].copy()
            mujoco.mj_jacDot(m, d, jp1, jr1, point, self.rod_body[k])
            mujoco.mj_jacDot(m, d, jp2, jr2, point, self.platform_body)
            out[3 * k:3 * k + 3] = (jp1 - jp2) @ d.qvel
        return out

    def drive_rates(self, pose: Pose, twist: Sequence[float]) -> np.ndarray:
        """The six hinge rates [rad/s] of a platform twist, through MuJoCo's loop Jacobian."""
        self.set_pose(pose)
        rot = np.asarray(pose.rotation_matrix())
        tw = np.asarray(twist, float)
        qvel = self._solve_dependent(np.concatenate((tw[:3], rot.T @ tw[3:])),
                                     np.zeros(self.eq_rows))
        return qvel[self.hinge_dof]

    def inverse_dynamics(
        self,
        pose: Pose,
        twist: Sequence[float] = (0.0,) * 6,
        accel: Sequence[float] = (0.0,) * 6,
    ) -> tuple[np.ndarray, dict[str, float]]:
        """The six hinge torques [N·m] and checks (constraint residuals, lstsq residual)."""
        m, d = self.m, self.d
        residual = self.set_pose(pose)
        rot = np.asarray(pose.rotation_matrix())
        tw, ac = np.asarray(twist, float), np.asarray(accel, float)
        # MuJoCo's free joint: linear velocity in the world, angular velocity in the body frame.
        plat_v = np.concatenate((tw[:3], rot.T @ tw[3:]))
        plat_a = np.concatenate((ac[:3], rot.T @ ac[3:]))
        d.qvel[:] = self._solve_dependent(plat_v, np.zeros(self.eq_rows))
        mujoco.mj_forward(m, d)
        vel_residual = float(np.abs(self._constraint_jacobian() @ d.qvel).max())
        qacc = self._solve_dependent(plat_a, -self._jdot_qvel())
        d.qacc[:] = qacc
        f = np.zeros(m.nv)
        mujoco.mj_rne(m, d, 1, f)
        Jc = self._constraint_jacobian()
        E = np.zeros((m.nv, 6))
        for k, dof in enumerate(self.hinge_dof):
            E[dof, k] = 1.0
        A = np.hstack((E, Jc.T))
        sol, *_ = np.linalg.lstsq(A, f, rcond=None)
        fit = float(np.abs(A @ sol - f).max())
        return sol[:6], {"position": residual, "velocity": vel_residual, "fit": fit}
