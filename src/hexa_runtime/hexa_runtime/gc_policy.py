"""Garbage-collector policy for processes with deadline threads (ROS-free, no clock but sleep).

CPython's cyclic collector holds the GIL for the whole of a collection, and a full (generation 2)
collection walks every tracked container that has survived so far. In the all-in-one demo
process that took 16-70 ms, growing with the data the run accumulates (measured with
``gc.callbacks``), which stalls every deadline thread of the process: the controller saw its
feedback go stale and faulted. ``gc.freeze()`` once after start-up is not enough, since what the
run allocates later still ends up in generation 2.

:func:`quiet_gc` does this instead: one collection and a freeze after start-up, no automatic
generation-2 collections any more (their threshold is set out of reach), and a daemon thread
that freezes the survivors every ``period`` seconds, so the younger generations stay small.
Generations 0 and 1 still run automatically and free young reference cycles (about 3 ms at most
here). The price: a cycle that becomes garbage only after it was frozen is never freed. In these
processes such cycles are rare (message objects are freed by reference counting); the frozen
count is in :func:`gc_stats`.
"""

from __future__ import annotations

import gc
import threading

__all__ = ["GEN2_THRESHOLD", "gc_stats", "quiet_gc"]

#: generation-2 threshold while :func:`quiet_gc` is in force (never reached in practice)
GEN2_THRESHOLD = 1 << 30

_lock = threading.Lock()
_thread: threading.Thread | None = None


def quiet_gc(period: float = 1.0) -> threading.Thread:
    """Collect, freeze, stop automatic full collections, freeze survivors every ``period`` s.

    Idempotent: a second call returns the running freezer thread.

    :raises ValueError: ``period`` is not a positive number of seconds.
    """
    global _thread
    if not (isinstance(period, (int, float)) and period > 0.0):
        raise ValueError(f"period must be a positive number of seconds, got {period!r}")
    with _lock:
        if _thread is not None and _thread.is_alive():
            return _thread
        gc.collect()
        gc.freeze()
        t0, t1, _ = gc.get_threshold()
        gc.set_threshold(t0, t1, GEN2_THRESHOLD)
        stop = threading.Event()

        def freezer() -> None:
            while not stop.wait(period):
                gc.freeze()

        _thread = threading.Thread(target=freezer, name="gc_freezer", daemon=True)
        _thread.start()
        return _thread


def gc_stats() -> dict[str, int]:
    """Objects frozen so far and the collections run per generation (for diagnostics)."""
    counts = gc.get_stats()
    return {
        "gc_frozen_objects": gc.get_freeze_count(),
        **{f"gc_collections_gen{i}": int(s["collections"]) for i, s in enumerate(counts)},
    }
