"""The compiled inverse dynamics (``hexa_dynamics.c`` through cffi), if it is built.

``lib`` is None when the extension is missing or ``HEXA_KINEMATICS_PURE=1`` turns the compiled
paths off; the pure-Python reference then runs (results agree to a few ulps). Missing is an
ImportError instead under ``HEXA_REQUIRE_COMPILED=1`` (:mod:`hexa_runtime.compiled`).
"""

from __future__ import annotations

import os
from typing import Any

from .model import DynamicsModel

ffi: Any = None
lib: Any = None
if os.environ.get("HEXA_KINEMATICS_PURE", "") in ("", "0"):
    try:
        from . import _cdyn  # type: ignore[attr-defined,unused-ignore]

        ffi, lib = _cdyn.ffi, _cdyn.lib
    except ImportError as exc:  # pragma: no cover - the extension is optional
        from hexa_runtime.compiled import missing

        missing("hexa_kinematics.dynamics._cdyn", exc)  # an error under HEXA_REQUIRE_COMPILED=1

#: True when the compiled inverse dynamics is in use.
COMPILED = lib is not None


def c_model(model: DynamicsModel, singular_pivot: float) -> Any:
    """The model as a ``hexa_dyn_model_t`` (cached on the frozen model)."""
    c = model.__dict__.get("_c_model")
    if c is None:
        c = ffi.new("hexa_dyn_model_t *")
        for name, values in model.c_fields(singular_pivot).items():
            setattr(c, name, values[0] if len(values) == 1 else list(values))
        object.__setattr__(model, "_c_model", c)
    return c
