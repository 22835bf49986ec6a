"""Registering this package's python-can interfaces (``hexa_virtual``, ``hexa_ipc``)."""

from __future__ import annotations


def register_backend(interface: str, module: str, class_name: str) -> None:
    """Make ``can.Bus(interface=interface, ...)`` open ``module.class_name`` in this process."""
    from can import interfaces, util

    interfaces.BACKENDS[interface] = (module, class_name)
    # python-can checks the name against VALID_INTERFACES, imported by value into can.util.
    for mod in (interfaces, util):
        valid: frozenset[str] = getattr(mod, "VALID_INTERFACES", frozenset())
        if interface not in valid:
            setattr(mod, "VALID_INTERFACES", frozenset(valid | {interface}))  # noqa: B010
