"""The demo's summary says in words whether each process kept its cycle (pure logic, no ROS)."""

from __future__ import annotations

from hexa_bringup.demo import keeping_up

HOST = {"cycles": 12000, "overruns": 20, "rx_backlog_dropped": 0, "rx_backlog_max": 8}
TARGET = {"process": True, "impl": "C firmware", "cycles": 12000, "missed": 0, "caught_up": 0,
          "lateness_p99_ms": 0.05, "lateness_max_ms": 0.8, "bus_dropped": 0}  # fmt: skip


def test_a_machine_that_keeps_up_is_said_to() -> None:
    words = keeping_up({"host_cycle": HOST, "target_sim": TARGET, "cpu_percent": {"x": 4.0}})
    assert words[0].startswith("host cycle kept up: 20 of 12000 cycles overran (0.17 %)")
    assert words[1].startswith("target (C firmware, its own process) kept its cycle")
    assert words[2] == "CPU (% of one core): x 4"


def test_a_machine_that_cannot_keep_up_is_named_in_words() -> None:
    host = {**HOST, "overruns": 850, "rx_backlog_dropped": 4000, "rx_backlog_max": 256,
            "rx_backlog_dropped_in_scenario": 3700}  # fmt: skip
    target = {**TARGET, "missed": 300, "lateness_p99_ms": 9.0, "bus_dropped": 12}
    words = keeping_up({"host_cycle": host, "target_sim": target})
    assert "host cycle did NOT keep up: 850 of 12000 cycles overran" in words[0]
    assert (
        "4000 received frames dropped from read backlogs (3700 of them during the scenario)"
        " (largest 256 waiting" in words[0]
    )
    assert "did NOT keep its cycle" in words[1] and "300 cycles skipped" in words[1]
    assert "12 frames found a peer's queue full" in words[1]
    assert len(words) == 2  # no CPU figures given, no CPU line
