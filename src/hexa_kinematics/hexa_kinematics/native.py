"""The compiled fast path (``_fastkin.c``) of inverse() and forward(), if it is there.

``fast`` is the extension module, or None when it is not built or ``HEXA_KINEMATICS_PURE=1``
turns it off (then the pure-Python code runs; the results agree to a few ulps).
"""

from __future__ import annotations

import os
from types import ModuleType

fast: ModuleType | None
try:
    from . import _fastkin as fast
except ImportError:  # pragma: no cover - the extension is optional
    fast = None
if os.environ.get("HEXA_KINEMATICS_PURE", "") not in ("", "0"):
    fast = None

#: True when the compiled fast path of inverse() and forward() is in use.
COMPILED = fast is not None
