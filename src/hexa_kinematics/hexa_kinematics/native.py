"""The compiled fast path (``_fastkin.c``) of inverse() and forward(), if it is there.

``fast`` is the extension module, or None when it is not built or ``HEXA_KINEMATICS_PURE=1``
turns it off (then the pure-Python code runs; the results agree to a few ulps). Not built is an
ImportError instead with ``HEXA_REQUIRE_COMPILED=1`` (:mod:`hexa_runtime.compiled`).
"""

from __future__ import annotations

import os
from types import ModuleType

fast: ModuleType | None
try:
    from . import _fastkin as fast
except ImportError as exc:  # pragma: no cover - the extension is optional
    from hexa_runtime.compiled import missing

    missing("hexa_kinematics._fastkin", exc)  # an error under HEXA_REQUIRE_COMPILED=1
    fast = None
if os.environ.get("HEXA_KINEMATICS_PURE", "") not in ("", "0"):
    fast = None

#: True when the compiled fast path of inverse() and forward() is in use.
COMPILED = fast is not None
