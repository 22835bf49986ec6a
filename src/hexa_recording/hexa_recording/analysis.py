"""Tracking figures from a bag: drive states against setpoints, platform pose error, counts.

What the demo's summary and plots are made of (``hexa_bringup.demo``), from the topic bag alone,
so any recorded run (a live one, a replay, a golden bag) can be scored the same way: each drive
state against the setpoints interpolated at its stamp, and FK of both.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .bag_read import BagReadError, header_stamp, joint_values, read_bag

__all__ = ["Tracking", "bag_counts", "drive_series", "track"]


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
    try:
        recs, _ = read_bag(bag)
    except BagReadError as exc:
        print(f"hexa_recording: {exc}", file=sys.stderr)
        return np.zeros(0), np.zeros((0, 6)), np.zeros(0), np.zeros((0, 6))
    out: dict[str, tuple[list[float], list[list[float]]]] = {
        "/hexa/drive_setpoints": ([], []),
        "/hexa/drive_states": ([], []),
    }
    for r in recs:
        if r.topic in out:
            pos = joint_values(r.msg, "position")
            if pos:
                out[r.topic][0].append(header_stamp(r.msg.header))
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
