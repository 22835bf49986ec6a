"""The root of hexa_bringup's exceptions: :class:`BringupError`. ``SuiteError`` (the all-in-one
runner's arguments) and ``HostCycleError`` (the fused cycle's setup) are also ``ValueError``s;
``RegressError`` (a bag that cannot be regressed) is a BringupError only."""

from __future__ import annotations


class BringupError(Exception):
    """Base class of every error raised by hexa_bringup."""
