"""The bridge's compiled paths (``_fastbridge.c``), each beside its Python reference (ROS-free).

:func:`compiled` gives one of them, or None when the extension is not built (it is optional)
or ``HEXA_BRIDGE_PURE=1`` asks for the references: ``FeedbackAxes`` (:mod:`.feedback`),
``take_packets`` (:meth:`.ipc_bus.IpcBus._take_mmsg`) and ``encode_commands`` (two
:func:`.protocol.codec.encode_command` calls). Read when the object that uses it is made. With
``HEXA_REQUIRE_COMPILED=1`` (:mod:`hexa_runtime.compiled`) a path that is not built is an
ImportError naming it instead of None.
"""

from __future__ import annotations

import os
from typing import Any

from hexa_runtime.compiled import missing

__all__ = ["compiled"]


def compiled(name: str) -> Any:
    """``_fastbridge.<name>``, or None: not built, not on this platform, or
    ``HEXA_BRIDGE_PURE=1``. Not built or not there: an ImportError under
    ``HEXA_REQUIRE_COMPILED=1``."""
    if os.environ.get("HEXA_BRIDGE_PURE", "") not in ("", "0"):
        return None
    try:
        from . import _fastbridge
    except ImportError as exc:  # the extension is optional: the references run
        missing("hexa_hil_bridge._fastbridge", exc)
        return None
    path = getattr(_fastbridge, name, None)
    if path is None:
        missing(f"hexa_hil_bridge._fastbridge.{name}")
    return path
