"""The root of hexa_hil_bridge's exceptions.

Everything this package raises derives from :class:`HilBridgeError`, and each error also from
the standard type a caller would expect (``ValueError`` for bad input or configuration,
``RuntimeError`` for a process or build that failed), so ``except ValueError`` keeps working:

- ``ValueError``: ``BridgeError`` (a command or parameter), ``ProtocolError`` (a frame:
  ``UnknownIdError``, ``LengthError``, ``CrcError``, ``RangeError``), ``FirmwareConfigError``,
  ``PlantConfigError``, ``TargetConfigError``
- ``RuntimeError``: ``BuildError`` (the C target), ``TargetProcessError``

Recording and replay (``RecorderError``, ``ReplayError``) are hexa_recording's
(:class:`hexa_recording.RecordingError`).
"""

from __future__ import annotations


class HilBridgeError(Exception):
    """Base class of every error raised by hexa_hil_bridge."""
