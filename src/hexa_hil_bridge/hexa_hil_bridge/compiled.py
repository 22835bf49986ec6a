"""The bridge's compiled paths (``_fastbridge.c``), each beside its Python reference (ROS-free).

:func:`compiled` gives one of them, or None when the extension is not built (it is optional)
or ``HEXA_BRIDGE_PURE=1`` asks for the references: ``FeedbackAxes`` (:mod:`.feedback`),
``take_packets`` (:meth:`.ipc_bus.IpcBus._take_mmsg`) and ``encode_commands`` (two
:func:`.protocol.codec.encode_command` calls). Read when the object that uses it is made.
"""

from __future__ import annotations

import os
from typing import Any

__all__ = ["compiled"]


def compiled(name: str) -> Any:
    """``_fastbridge.<name>``, or None: not built, not on this platform, or
    ``HEXA_BRIDGE_PURE=1``."""
    if os.environ.get("HEXA_BRIDGE_PURE", "") not in ("", "0"):
        return None
    try:
        from . import _fastbridge
    except ImportError:  # the extension is optional: the references run
        return None
    return getattr(_fastbridge, name, None)
