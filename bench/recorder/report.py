"""Figures of bench.recorder's repeats: median [min-max], printed."""

from __future__ import annotations

import statistics
from collections.abc import Sequence


def spread(values: Sequence[float]) -> dict[str, float]:
    return {
        "median": statistics.median(values),
        "min": min(values),
        "max": max(values),
        "n": len(values),
    }


def fmt(s: dict[str, float], scale: float = 1.0, digits: int = 0) -> str:
    return (
        f"{s['median'] * scale:,.{digits}f} "
        f"[{s['min'] * scale:,.{digits}f}-{s['max'] * scale:,.{digits}f}]"
    )
