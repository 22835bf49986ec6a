"""The demo's figures from its bag: drive tracking, platform pose error, counts, plots."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class Tracking:
    """Drive and pose tracking over the scenario: measured states against the setpoints
    interpolated at their stamps, and FK of both (every ``len(t) // 4000``-th sample)."""

    t: np.ndarray  #: (N,) drive-state stamps in the scenario (s, epoch)
    cmd: np.ndarray  #: (N, 6) commanded drive positions at those stamps (rad)
    q: np.ndarray  #: (N, 6) measured (rad)
    err: np.ndarray  #: (N, 6) cmd - q (rad)
    idx: np.ndarray  #: indices of the samples whose pose error was computed
    pos_err: np.ndarray  #: (M,) m; inf where FK of the measured drives failed
    ang_err: np.ndarray  #: (M,) deg; inf likewise
    fk_failures: int

    def figures(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """The summary's ``tracking`` and ``pose_error`` entries."""
        rms = np.sqrt((self.err**2).mean(axis=0))
        peak = np.abs(self.err).max(axis=0)
        pe, ae = self.pos_err, self.ang_err
        return (
            {
                "samples": int(len(self.t)),
                "rms_mrad": [round(float(v) * 1e3, 4) for v in rms],
                "max_mrad": [round(float(v) * 1e3, 4) for v in peak],
            },
            {
                "samples": int(len(self.idx)),
                "position_rms_mm": round(float(np.sqrt((pe**2).mean())) * 1e3, 5),
                "position_max_mm": round(float(pe.max()) * 1e3, 5),
                "angle_rms_deg": round(float(np.sqrt((ae**2).mean())), 6),
                "angle_max_deg": round(float(ae.max()), 6),
            },
        )


def track(bag: Path, lo: float, hi: float) -> Tracking | None:
    """Tracking of the drive states stamped in [lo, hi] in ``bag`` (the topic bag); None when
    the bag holds fewer than 10 setpoints or states."""
    from hexa_kinematics import Geometry, forward

    sp_t, sp_q, st_t, st_q = drive_series(bag)
    if len(sp_t) < 10 or len(st_t) < 10:
        return None
    sel = (st_t >= lo) & (st_t <= hi)
    t, q = st_t[sel], st_q[sel]
    order = np.argsort(sp_t)
    sp_t, sp_q = sp_t[order], sp_q[order]
    cmd = np.column_stack([np.interp(t, sp_t, sp_q[:, k]) for k in range(6)])
    g = Geometry.default()
    pos_err, ang_err = [], []
    est = None
    idx = np.arange(0, len(t), max(1, len(t) // 4000))
    fk_failures = 0
    for k in idx:
        try:
            want = forward(g, list(cmd[k]), est)
            got = forward(g, list(q[k]), want)
        except ValueError:  # e.g. measured drives far off after a fault: no assembly
            fk_failures += 1
            pos_err.append(math.inf)
            ang_err.append(math.inf)
            continue
        est = want
        d, a = got.distance(want)
        pos_err.append(d)
        ang_err.append(a)
    return Tracking(t, cmd, q, cmd - q, idx, np.asarray(pos_err),
                    np.degrees(np.asarray(ang_err)), fk_failures)  # fmt: skip


def drive_series(bag: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(setpoint stamps, setpoint positions, state stamps, state positions) from the bag."""
    from .regress import RegressError, _ordered, _stamp, read_bag

    try:
        recs, _ = read_bag(bag)
    except RegressError as exc:
        print(f"demo: {exc}", file=sys.stderr)
        return np.zeros(0), np.zeros((0, 6)), np.zeros(0), np.zeros((0, 6))
    out: dict[str, tuple[list[float], list[list[float]]]] = {
        "/hexa/drive_setpoints": ([], []),
        "/hexa/drive_states": ([], []),
    }
    for r in recs:
        if r.topic in out:
            pos = _ordered(r.msg, "position")
            if pos:
                out[r.topic][0].append(_stamp(r.msg.header))
                out[r.topic][1].append(pos)
    (a, b), (c, d) = out["/hexa/drive_setpoints"], out["/hexa/drive_states"]
    return np.asarray(a), np.asarray(b), np.asarray(c), np.asarray(d)


def bag_counts(directory: Path) -> dict[str, Any]:
    """Messages per topic in every file of the bag, read back with the mcap library."""
    from mcap.reader import make_reader

    out: dict[str, Any] = {}
    for f in sorted(directory.glob("*.mcap")):
        with f.open("rb") as fh:
            summary = make_reader(fh).get_summary()
        counts: dict[str, int] = {}
        if summary is not None and summary.statistics is not None:
            for cid, n in summary.statistics.channel_message_counts.items():
                counts[summary.channels[cid].topic] = int(n)
        out[f.name] = {"bytes": f.stat().st_size, "messages": counts}
    return out


def plot_run(
    out: Path,
    phases: list[dict[str, Any]],
    t: np.ndarray,
    cmd: np.ndarray,
    q: np.ndarray,
    err: np.ndarray,
    pose: tuple[np.ndarray, np.ndarray, np.ndarray],
    loop: dict[str, Any],
    t_ref: float,
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hexa_hil_bridge.bridge_core import JOINT_NAMES

    def shade(ax: Any) -> None:
        for i, p in enumerate(phases):
            if "stamp_range" not in p:
                continue
            a, b = p["stamp_range"][0] - t_ref, p["stamp_range"][1] - t_ref
            ax.axvspan(a, b, color="0.93" if i % 2 else "0.86", zorder=0)
            ax.text((a + b) / 2, 1.0, p["phase"], transform=ax.get_xaxis_transform(),
                    ha="center", va="bottom", fontsize=7)  # fmt: skip

    fig, axes = plt.subplots(6, 2, figsize=(14, 13), sharex=True)
    for k in range(6):
        a1, a2 = axes[k]
        shade(a1)
        a1.plot(t, np.degrees(cmd[:, k]), lw=1.6, color="tab:blue", label="commanded")
        a1.plot(t, np.degrees(q[:, k]), lw=0.8, ls="--", color="tab:orange", label="measured")
        a1.set_ylabel(f"{JOINT_NAMES[k]}\n[deg]")
        shade(a2)
        a2.plot(t, err[:, k] * 1e3, lw=0.6, color="tab:red")
        rms = float(np.sqrt((err[:, k] ** 2).mean())) * 1e3
        a2.set_ylabel("error [mrad]")
        a2.text(0.01, 0.85, f"RMS {rms:.3f} mrad", transform=a2.transAxes, fontsize=8)
    axes[0][0].legend(loc="lower left", fontsize=8)
    axes[0][0].set_title("drive position: commanded vs measured", pad=14)
    axes[0][1].set_title("tracking error (commanded − measured)", pad=14)
    axes[-1][0].set_xlabel("time [s]")
    axes[-1][1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(out / "demo_drives.png", dpi=90)
    plt.close(fig)

    tp, pe, ae = pose
    fig, (b1, b2) = plt.subplots(2, 1, figsize=(12, 6), sharex=True)
    for ax in (b1, b2):
        shade(ax)
    b1.plot(tp, pe * 1e3, lw=0.8, color="tab:purple")
    b1.set_ylabel("position error [mm]")
    b1.set_title("platform pose error: FK(commanded drives) vs FK(measured drives)", pad=14)
    b2.plot(tp, ae, lw=0.8, color="tab:green")
    b2.set_ylabel("orientation error [deg]")
    b2.set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(out / "demo_pose_error.png", dpi=90)
    plt.close(fig)

    fig, axes2 = plt.subplots(1, 2, figsize=(12, 4))
    for ax, (name, d) in zip(axes2, loop.items(), strict=True):
        periods = np.asarray(d.get("samples_us", []))
        if periods.size:
            ax.hist(periods, bins=200, log=True, color="tab:blue")
        ax.axvline(d["nominal_us"], color="k", lw=0.8)
        ax.set_title(
            f"{name}: p50 {d['p50_us']:.0f} µs, p99 {d['p99_us']:.0f} µs, max {d['max_us']:.0f} µs"
        )
        ax.set_xlabel("loop period [µs]")
        ax.set_ylabel("count")
    fig.tight_layout()
    fig.savefig(out / "demo_loop_period.png", dpi=90)
    plt.close(fig)
