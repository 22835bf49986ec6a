"""hexa_recording is installed as a package of its own, and the bridge's old names still work."""

from __future__ import annotations

import subprocess
import sys

from ament_index_python.packages import get_package_share_directory

import hexa_recording
from hexa_recording import RecordingError, bag_recover, recorder_node, replay_node
from hexa_recording.bag_format import RecorderError
from hexa_recording.replay import ReplayError


def test_installed_with_its_executables() -> None:
    share = get_package_share_directory("hexa_recording")
    assert share.endswith("share/hexa_recording")
    assert hexa_recording.__version__ == "0.1.0"


def test_errors_derive_from_the_root_and_the_standard_types() -> None:
    assert issubclass(RecorderError, RecordingError)
    assert issubclass(bag_recover.RecoverError, RecorderError)
    assert issubclass(ReplayError, RecordingError) and issubclass(ReplayError, ValueError)


def test_the_old_module_names_are_the_same_programs() -> None:
    from hexa_hil_bridge import bag_recover as old_recover
    from hexa_hil_bridge import recorder_node as old_recorder
    from hexa_hil_bridge import replay_node as old_replay

    assert old_recorder.main is recorder_node.main
    assert old_recorder.PARAMETERS is recorder_node.PARAMETERS
    assert old_replay.main is replay_node.main
    assert old_recover.main is bag_recover.main


def test_the_old_module_name_runs_as_a_program(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # recover on an empty folder: nothing to do, exit 0, through the old -m name
    out = subprocess.run(
        [sys.executable, "-m", "hexa_hil_bridge.bag_recover", str(tmp_path)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert out.returncode == 0, out.stdout + out.stderr
