"""hexa_recording's error tree (its install and the bridge's old names: test/test_packages.py)."""

from __future__ import annotations

from hexa_recording import RecordingError, bag_recover
from hexa_recording.bag_format import RecorderError
from hexa_recording.replay import ReplayError


def test_errors_derive_from_the_root_and_the_standard_types() -> None:
    assert issubclass(RecorderError, RecordingError)
    assert issubclass(bag_recover.RecoverError, RecorderError)
    assert issubclass(ReplayError, RecordingError) and issubclass(ReplayError, ValueError)
