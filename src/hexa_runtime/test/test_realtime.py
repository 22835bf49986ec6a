"""hexa_runtime.realtime.check_priority: what a SCHED_FIFO request may be (the scheduling
itself is tested with the threads that ask for it: controller, bridge, target_sim)."""

import pytest

from hexa_runtime.realtime import check_priority


@pytest.mark.parametrize("value", [0, 1, 50, 99])
def test_valid_priorities_pass_through(value: int) -> None:
    assert check_priority(value) == value


@pytest.mark.parametrize("value", [-1, 100, 50.0, "50", True, None])
def test_anything_else_is_refused_with_the_name_and_what_is_allowed(value: object) -> None:
    with pytest.raises(ValueError, match=r"^realtime_priority must be an integer in 0\.\.99 "):
        check_priority(value, "realtime_priority")
