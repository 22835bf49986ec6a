"""Marks for the whole tree (docs/testing.md): ``live`` on every test that runs on the wall clock.

A ``live`` test starts processes or real-time threads and talks to them over DDS, hexa_ipc,
SocketCAN or a python-can bus in real time: it shows the wiring and the order of events, with
generous deadlines, and takes seconds. Every other test is deterministic (pure functions, the
lockstep rig, a simulated clock) and fast: ``pytest -m "not live"`` runs those. The list is by
file, or by file and test name where a file holds both kinds; test/test_markers.py keeps it
honest (each entry exists, and a test that starts a ROS session is in it).
"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent

#: files whose every test is live
LIVE_FILES = {
    "src/hexa_hil_bridge/test/test_bridge_with_target.py",
    "src/hexa_hil_bridge/test/test_can_tap.py",
    "test/test_all_in_one.py",
    "test/test_bench_host_cycle.py",
    "test/test_clean_shutdown.py",
    "test/test_controller_any_node.py",
    "test/test_controller_realtime.py",
    "test/test_dds_loopback.py",
    "test/test_demo.py",
    "test/test_forged_feedback.py",
    "test/test_goal_actions.py",
    "test/test_goal_flood.py",
    "test/test_hil_bridge_dds.py",
    "test/test_hil_bridge_lifecycle.py",
    "test/test_hil_bridge_recording.py",
    "test/test_ik_payload_dds.py",
    "test/test_ik_service_dds.py",
    "test/test_record_roundtrip.py",
    "test/test_recorder_dds.py",
    "test/test_replay_dds.py",
    "test/test_solve_ik_dds.py",
    "test/test_target_outlives_no_owner.py",
    "test/uml/test_bridge_socketcan.py",
    "test/uml/test_vcan_socketcan.py",
}
#: (file, test function) of the live tests in files that also hold deterministic ones
LIVE_TESTS = {
    ("src/hexa_hil_bridge/test/test_c_target.py", "test_executable_over_hexa_ipc"),
    ("src/hexa_hil_bridge/test/test_target_sim.py", "test_real_time_mode_one_second_at_500_hz"),
    ("src/hexa_hil_bridge/test/test_target_sim.py", "test_console_script_stops_cleanly_on_sigterm"),
    (
        "src/hexa_hil_bridge/test/test_target_sim.py",
        "test_after_waking_late_the_loop_catches_up_instead_of_skipping",
    ),
    (
        "src/hexa_hil_bridge/test/test_target_sim.py",
        "test_after_skipping_the_next_cycle_has_the_time_it_runs_at",
    ),
    (
        "src/hexa_recording/test/test_mcap_writer.py",
        "test_a_sigkilled_recording_reads_back_and_is_recovered",
    ),
    ("test/test_host_cycle.py", "test_all_in_one_runs_the_suite_on_the_host_cycle"),
    (
        "test/test_host_cycle.py",
        "test_without_ik_service_the_host_cycle_controller_takes_setpoints_from_the_topic",
    ),
}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    live = pytest.mark.live
    for item in items:
        path = Path(str(item.fspath)).resolve()
        rel = path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT) else ""
        name = getattr(item, "originalname", item.name)
        if rel in LIVE_FILES or (rel, name) in LIVE_TESTS:
            item.add_marker(live)
