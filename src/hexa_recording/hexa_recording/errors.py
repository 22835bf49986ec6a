"""The root of hexa_recording's exceptions.

Everything this package raises derives from :class:`RecordingError`, and each error also from
the standard type a caller would expect:

- ``RecorderError`` (recording failed; ``RecoverError``: a bag could not be recovered)
- ``ReplayError`` (a bag that cannot be replayed as asked), a ``ValueError``
- ``BagReadError`` (a bag that cannot be read back), a ``ValueError``
"""

from __future__ import annotations


class RecordingError(Exception):
    """Base class of every error raised by hexa_recording."""
