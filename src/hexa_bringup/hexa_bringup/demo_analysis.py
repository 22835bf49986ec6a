"""The demo's plots; its figures come from :mod:`hexa_recording.analysis` (names kept here)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hexa_recording.analysis import Tracking, bag_counts, drive_series, track

__all__ = ["Tracking", "bag_counts", "drive_series", "plot_run", "steady_torques", "track"]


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


def steady_torques(bag: Path, t_lo: float, t_hi: float, payload: tuple[float, Any]) -> Any:
    """The drives' torque measured at rest in ``[t_lo, t_hi]`` (stamps, s) beside the one the
    inverse dynamics predicts to hold that pose with ``payload`` (kg, centre of mass [m]):
    ``{"measured_nm", "reported_nm", "predicted_nm", "setpoint_effort_nm", "samples"}`` (N·m per
    drive, averaged over the window): measured is the torque the motors apply (the controller's
    command: at rest the current loop has settled on it), reported the target's own applied
    torque in its TARGET_EFFORT frames (0.1 N·m resolution), or None without data."""
    from hexa_kinematics import forward
    from hexa_kinematics.dynamics import DynamicsModel, Payload, gravity_torques
    from hexa_recording.bag_read import BagReadError, header_stamp, joint_values, read_bag

    try:
        recs, _ = read_bag(bag)
    except BagReadError:
        return None
    eff: list[list[float]] = []
    pos: list[list[float]] = []
    sp_eff: list[list[float]] = []
    cmd: list[list[float]] = []
    for r in recs:
        if r.topic not in ("/hexa/drive_states", "/hexa/drive_setpoints", "/hexa/drive_commands"):
            continue
        t = header_stamp(r.msg.header)
        if not t_lo <= t <= t_hi:
            continue
        e = joint_values(r.msg, "effort")
        q = joint_values(r.msg, "position")
        if r.topic == "/hexa/drive_states" and e and q:
            eff.append(e)
            pos.append(q)
        elif r.topic == "/hexa/drive_setpoints" and e:
            sp_eff.append(e)
        elif r.topic == "/hexa/drive_commands" and e:
            cmd.append(e)
    if not eff or not cmd:
        return None
    model = DynamicsModel.default().with_payload(Payload.point(payload[0], tuple(payload[1])))
    q = np.mean(np.asarray(pos), axis=0)
    pose = forward(model.geometry, tuple(q.tolist()))
    return {
        "measured_nm": np.mean(np.asarray(cmd), axis=0).tolist(),
        "reported_nm": np.mean(np.asarray(eff), axis=0).tolist(),
        "predicted_nm": list(gravity_torques(model, pose)),
        "setpoint_effort_nm": np.mean(np.asarray(sp_eff), axis=0).tolist() if sp_eff else None,
        "samples": len(eff),
    }
