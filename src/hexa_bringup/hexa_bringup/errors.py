"""The root of hexa_bringup's exceptions: :class:`BringupError`. ``SuiteError`` (the all-in-one
runner's arguments) is also a ``ValueError``; ``RegressError`` (a bag that cannot be regressed)
is a BringupError only. (``HostCycleError`` is hexa_runtime's, a ``ValueError``.)"""

from __future__ import annotations


class BringupError(Exception):
    """Base class of every error raised by hexa_bringup."""
