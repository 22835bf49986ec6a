"""The workspace figures (matplotlib, imported only when a figure is drawn): xy slices,
sections, overview, tilt and condition maps of an :class:`~.analysis.Analysis`."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..geometry import Geometry
from ..jacobian import condition_number_batch
from .analysis import FILES, LEVEL, Analysis, FloatArray, _window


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
