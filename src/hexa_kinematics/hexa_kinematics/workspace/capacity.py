"""Payload capacity over the reachable workspace (docs/dynamics.md, "Torque-feasible plans and
capacity maps"): for every feasible node of the level voxel workspace, the largest point
payload the drives can hold still (continuous limit), the largest they can carry in a given
acceleration (peak limit), and the worst drive torque with a reference payload
(:func:`~hexa_kinematics.dynamics.capacity.payload_capacity`). Written as a table
(``payload_capacity.csv``), a figure (``payload_capacity.png``) and a summary in the report.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..dynamics.capacity import payload_capacity
from ..dynamics.model import DynamicsModel
from ..geometry import JOINT_NAMES
from .analysis import LEVEL, FloatArray, VoxelWorkspace

__all__ = ["CAPACITY_FILES", "CapacityMap", "capacity_map", "plot_capacity", "write_capacity"]

CAPACITY_FILES = ("payload_capacity.csv", "payload_capacity.png")
MM = 1e3


@dataclass(frozen=True)
class CapacityMap:
    """Per feasible node (M,): ``positions`` (M, 3) m, ``static_kg``, ``accel_kg``,
    ``worst_torque`` N·m (holding ``mass`` kg still) and ``worst_drive`` (index); and the
    inputs: ``com`` (hexa_platform), ``accel`` (the platform's (a, α), base frame), ``mass``."""

    positions: FloatArray
    static_kg: FloatArray
    accel_kg: FloatArray
    worst_torque: FloatArray
    worst_drive: np.ndarray
    com: tuple[float, float, float]
    accel: tuple[float, ...]
    mass: float

    def report(self, home: Sequence[float]) -> dict[str, Any]:
        """The summary for ``workspace.json``."""
        i = int(np.argmin(np.linalg.norm(self.positions - np.asarray(home), axis=1)))

        def stats(v: FloatArray) -> dict[str, float]:
            f = v[np.isfinite(v)]
            return {"min": float(f.min()), "median": float(np.median(f)), "max": float(f.max())}

        return {
            "nodes": int(self.positions.shape[0]),
            "payload_com_m": list(self.com),
            "acceleration": list(self.accel),
            "reference_payload_kg": self.mass,
            "static_capacity_kg": stats(self.static_kg),
            "accel_capacity_kg": stats(self.accel_kg),
            "worst_torque_nm": stats(self.worst_torque),
            "at_home": {"static_capacity_kg": float(self.static_kg[i]),
                        "accel_capacity_kg": float(self.accel_kg[i]),
                        "worst_torque_nm": float(self.worst_torque[i]),
                        "worst_drive": JOINT_NAMES[int(self.worst_drive[i])]},
        }


def capacity_map(
    model: DynamicsModel,
    vox: VoxelWorkspace,
    com: Sequence[float] = (0.0, 0.0, 0.0),
    accel: Sequence[float] = (0.0, 0.0, 2.0, 0.0, 0.0, 0.0),
    mass: float = 3.0,
) -> CapacityMap:
    """The capacity of every feasible node of ``vox`` (level, yaw 0)."""
    i, j, k = np.nonzero(vox.feasible)
    P = np.column_stack((vox.xs[i], vox.ys[j], vox.zs[k]))
    Q = np.tile(np.asarray(LEVEL, dtype=np.float64), (P.shape[0], 1))
    c3 = (float(com[0]), float(com[1]), float(com[2]))
    static = payload_capacity(model, P, Q, c3, mass=mass)
    A = np.tile(np.asarray(accel, dtype=np.float64), (P.shape[0], 1))
    moving = payload_capacity(model, P, Q, c3, accels=A)
    return CapacityMap(P, static.max_payload, moving.max_payload, static.worst_torque,
                       static.worst_drive, c3, tuple(float(a) for a in accel), float(mass))


def write_capacity(cm: CapacityMap, out: Path, home_height: float) -> list[Path]:
    """Write :data:`CAPACITY_FILES` into ``out``; returns their paths."""
    table, figure = (out / name for name in CAPACITY_FILES)
    names = np.array(JOINT_NAMES + ("",))[cm.worst_drive]
    with table.open("w", encoding="utf-8") as f:
        f.write(f"# payload capacity, point payload at {list(cm.com)} m (hexa_platform), level "
                f"poses; accel_kg in (a, alpha) = {list(cm.accel)}; worst torque holding "
                f"{cm.mass:g} kg\n")
        f.write("x_m,y_m,z_m,static_kg,accel_kg,worst_torque_nm,worst_drive\n")
        for p, s, a, w, d in zip(cm.positions.tolist(), cm.static_kg.tolist(),
                                 cm.accel_kg.tolist(), cm.worst_torque.tolist(), names,
                                 strict=True):
            f.write(f"{p[0]:.4f},{p[1]:.4f},{p[2]:.4f},{s:.4f},{a:.4f},{w:.4f},{d}\n")
    plot_capacity(cm, figure, home_height)
    return [table, figure]


def _slice(cm: CapacityMap, axis: int, value: float, values: FloatArray) -> tuple[Any, ...]:
    """A 2-D grid of ``values`` on the plane ``positions[:, axis] == value`` (nearest layer)."""
    col = cm.positions[:, axis]
    layer = np.unique(col)[np.argmin(np.abs(np.unique(col) - value))]
    sel = np.isclose(col, layer)
    a, b = [c for c in range(3) if c != axis]
    ua, ub = np.unique(cm.positions[sel, a]), np.unique(cm.positions[sel, b])
    grid = np.full((ua.size, ub.size), np.nan)
    grid[np.searchsorted(ua, cm.positions[sel, a]), np.searchsorted(ub, cm.positions[sel, b])] = (
        values[sel])
    return ua, ub, grid, float(layer)


def plot_capacity(cm: CapacityMap, path: Path, home_height: float) -> None:
    """Static capacity on the home-height section and on the xz section through the axis."""
    from .plots import _edges, _pyplot

    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.8))
    vmax = float(np.nanmax(cm.static_kg))
    for ax, (axis, value, labels) in zip(
        axes, ((2, home_height, ("x", "y")), (1, 0.0, ("x", "z"))), strict=True
    ):
        ua, ub, grid, layer = _slice(cm, axis, value, cm.static_kg)
        mesh = ax.pcolormesh(_edges(ua) * MM, _edges(ub) * MM, grid.T, cmap="viridis",
                             vmin=0.0, vmax=vmax, shading="flat", rasterized=True)
        ax.set_aspect("equal")
        ax.set_xlabel(f"{labels[0]} [mm]")
        ax.set_ylabel(f"{labels[1]} [mm]")
        ax.set_title(f"{'z' if axis == 2 else 'y'} = {layer * MM:.1f} mm")
        fig.colorbar(mesh, ax=ax, shrink=0.85).set_label("largest payload held still [kg]")
    fig.suptitle(f"Payload capacity (continuous torque limit), point payload at "
                 f"{[round(c, 3) for c in cm.com]} m, level platform")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
