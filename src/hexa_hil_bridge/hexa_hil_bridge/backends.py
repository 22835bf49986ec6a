"""This package's python-can interfaces (``hexa_virtual``, ``hexa_ipc``).

They are registered the way python-can documents: the ``can.interface`` entry points of
``setup.py``, read when ``can`` is imported, so ``can.Bus(interface="hexa_ipc")`` works in any
program once the package is installed. :func:`register_backend` is the fallback for code run
from a source tree without the installed metadata: it adds a missing name, and nothing else.
"""

from __future__ import annotations


def register_backend(interface: str, module: str, class_name: str) -> None:
    """Make ``can.Bus(interface=interface, ...)`` open ``module.class_name`` in this process, if
    the entry point did not already."""
    from can import interfaces, util

    if interface in interfaces.BACKENDS:
        return
    interfaces.BACKENDS[interface] = (module, class_name)
    # python-can checks the name against VALID_INTERFACES, imported by value into can.util.
    for mod in (interfaces, util):
        valid: frozenset[str] = getattr(mod, "VALID_INTERFACES", frozenset())
        if interface not in valid:
            setattr(mod, "VALID_INTERFACES", frozenset(valid | {interface}))  # noqa: B010
