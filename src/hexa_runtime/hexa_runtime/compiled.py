"""The one rule for the suite's optional compiled extensions (ROS-free).

``_fastkin`` (hexa_kinematics), ``_fastbridge`` (hexa_hil_bridge) and ``_fastctl``
(hexa_controller) are optional: when one is not built, its Python reference runs, with the same
results, only slower. That fallback is silent, so a broken build would pass every test on the
references. ``HEXA_REQUIRE_COMPILED=1`` (CI sets it: ``.ci/run``) turns it into an error: where a
package would fall back it calls :func:`missing` (or :func:`require` when it is imported), which
then raises an ImportError naming the module.

An explicit ``HEXA_*_PURE=1`` is not a fallback (it asks for the references) and still wins.
"""

from __future__ import annotations

import importlib
import os

__all__ = ["REQUIRE_ENV", "missing", "require", "required"]

#: the environment switch: set (and not "0"), a missing compiled path is an error
REQUIRE_ENV = "HEXA_REQUIRE_COMPILED"


def _on(name: str) -> bool:
    return os.environ.get(name, "") not in ("", "0")


def required() -> bool:
    """True when ``HEXA_REQUIRE_COMPILED`` asks for every compiled path."""
    return _on(REQUIRE_ENV)


def missing(module: str, cause: BaseException | None = None) -> None:
    """Say that the compiled ``module`` is not there: raises ImportError (naming it) when
    :func:`required`, else returns and the caller falls back to its Python reference."""
    if not required():
        return
    why = f": {cause}" if cause is not None else ""
    raise ImportError(
        f"{module} is missing and {REQUIRE_ENV}=1 requires every compiled path (build it with "
        f"`make build`){why}",
        name=module,
    )


def require(module: str, pure_env: str) -> None:
    """At a package's import: when :func:`required` (and ``pure_env`` does not ask for the
    references), import the compiled ``module`` now, so that a missing one is an ImportError
    naming it before any code falls back to its reference."""
    if not required() or _on(pure_env):
        return
    try:
        importlib.import_module(module)
    except ImportError as exc:
        missing(module, exc)
