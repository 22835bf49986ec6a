"""GoalOutcomes: how a goal ends, decided from measured poses, the controller and the time."""

from __future__ import annotations

import math

import pytest

import hexa_kinematics as hk
from hexa_kinematics.goal_outcome import ArrivalConfig, GoalOutcomes, OutcomeCode
from hexa_kinematics.goal_stream import GoalEvent, GoalStatusCode

G = hk.Geometry.default()
TARGET = hk.Pose.from_rpy(0.01, 0.0, G.home_height, 0.0, 0.0, 0.1)
NEAR = hk.Pose.from_rpy(0.01 + 1e-4, 0.0, G.home_height, 0.0, 0.0, 0.1)  # 0.1 mm off
FAR = hk.Pose.from_rpy(0.0, 0.0, G.home_height, 0.0, 0.0, 0.0)


def active(goal_id: str = "pose-1") -> GoalEvent:
    return GoalEvent(goal_id, None, GoalStatusCode.ACTIVE, "accepted", TARGET)


def ended(goal_id: str = "pose-1") -> GoalEvent:
    return GoalEvent(goal_id, None, GoalStatusCode.SUCCEEDED, "reached")


def test_reached_only_after_the_setpoints_ended_and_within_the_tolerance() -> None:
    o = GoalOutcomes()
    assert o.stream_event(active(), 0.0) == []
    assert o.measured(TARGET, 0.1) == [], "the setpoints have not ended: not yet reached"
    assert o.stream_event(ended(), 1.0) == []
    assert o.measured(FAR, 1.01) == [], "outside the tolerance"
    out = o.measured(NEAR, 1.02)
    assert [x.code for x in out] == [OutcomeCode.REACHED]
    assert out[0].status == GoalStatusCode.SUCCEEDED
    assert out[0].position_error == pytest.approx(1e-4, abs=1e-9) and out[0].pose is NEAR
    assert out[0].text.startswith("reached: measured 0.1000 mm")
    assert o.goal_id == "" and o.measured(NEAR, 1.03) == [], "ended once"


def test_not_reached_when_the_settle_time_runs_out() -> None:
    o = GoalOutcomes(ArrivalConfig(settle_timeout=0.5))
    o.stream_event(active(), 0.0)
    o.stream_event(ended(), 1.0)
    for k in range(1, 50):  # far poses keep coming: the feedback is fine
        o.measured(FAR, 1.0 + k * 0.01)
        assert o.check(1.0 + k * 0.01) == []
    o.measured(FAR, 1.6)
    out = o.check(1.6)
    assert [x.code for x in out] == [OutcomeCode.NOT_REACHED]
    assert out[0].status == GoalStatusCode.ABORTED and "tolerance 0.2 mm" in out[0].text


def test_feedback_lost_while_a_goal_runs() -> None:
    o = GoalOutcomes(ArrivalConfig(feedback_timeout=0.25))
    o.measured(FAR, 0.0)
    o.stream_event(active(), 1.0)  # the last pose is older than the goal: counted from its start
    assert o.check(1.2) == []
    out = o.check(1.3)
    assert [x.code for x in out] == [OutcomeCode.FEEDBACK_LOST]
    assert "no drive state has arrived since the goal started" in out[0].text
    o.stream_event(active("pose-2"), 2.0)
    o.measured(FAR, 2.1)
    out = o.check(2.4)
    assert [x.code for x in out] == [OutcomeCode.FEEDBACK_LOST] and "for 0.300 s" in out[0].text


def test_the_controller_leaving_enabled_ends_the_goal_and_refuses_new_ones() -> None:
    o = GoalOutcomes()
    assert o.refusal() == "", "no controller heard: nothing to refuse on"
    assert o.controller("ENABLED: enabled (checks passed)", 0.0) == []
    o.stream_event(active(), 0.0)
    out = o.controller("ESTOP: e-stop requested", 0.5)
    assert [x.code for x in out] == [OutcomeCode.CONTROLLER]
    assert out[0].text == "the controller is ESTOP (e-stop requested)"
    assert "the controller is ESTOP" in o.refusal() and "/hexa/controller/enable" in o.refusal()
    o.controller("ENABLED: enabled", 1.0)
    assert o.refusal() == ""


def test_preempted_canceled_and_rejected() -> None:
    o = GoalOutcomes()
    o.stream_event(active("pose-1"), 0.0)
    pre = GoalEvent("pose-1", None, GoalStatusCode.PREEMPTED, "preempted by pose-2")
    assert [x.code for x in o.stream_event(pre, 0.1)] == [OutcomeCode.PREEMPTED]
    o.stream_event(active("pose-2"), 0.1)
    o.canceling("pose-2")
    o.stream_event(ended("pose-2"), 0.2)
    assert o.measured(TARGET, 0.3) == [], "a canceled goal is never reached"
    stop = GoalEvent("pose-2", None, GoalStatusCode.PREEMPTED, "canceled: stopped")
    out = o.stream_event(stop, 0.4)
    assert [x.code for x in out] == [OutcomeCode.CANCELED] and out[0].text.startswith("canceled")
    rej = GoalEvent("pose-3", None, GoalStatusCode.REJECTED, "goal is unreachable: ...")
    out = o.stream_event(rej, 0.5)
    assert [(x.code, x.text) for x in out] == [(OutcomeCode.REJECTED, rej.text)]
    assert o.counts["preempted"] == o.counts["canceled"] == o.counts["rejected"] == 1


def test_an_end_that_comes_before_its_active_event_still_starts_the_settling() -> None:
    """Another thread's tick can end a one-sample motion before the goal thread hands over
    the ACTIVE event: the goal must not wait forever."""
    o = GoalOutcomes()
    assert o.stream_event(ended("pose-7"), 1.0) == []
    o.stream_event(active("pose-7"), 1.001)
    assert [x.code for x in o.measured(NEAR, 1.01)] == [OutcomeCode.REACHED]


def test_a_new_goal_ends_a_settling_one_as_preempted() -> None:
    o = GoalOutcomes()
    o.stream_event(active("pose-1"), 0.0)
    o.stream_event(ended("pose-1"), 1.0)
    out = o.stream_event(active("pose-2"), 1.1)
    assert [(x.goal_id, x.code) for x in out] == [("pose-1", OutcomeCode.PREEMPTED)]
    assert o.goal_id == "pose-2"


@pytest.mark.parametrize(
    "field, value",
    [
        ("position_tolerance", 0.0),
        ("angle_tolerance", -1.0),
        ("settle_timeout", math.inf),
        ("feedback_timeout", True),
    ],  # fmt: skip
)
def test_bad_configuration_is_refused(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        ArrivalConfig(**{field: value})  # type: ignore[arg-type]


def test_measured_goals_end_on_the_drives_fk_and_halt_when_nothing_follows() -> None:
    from hexa_kinematics.goal_outcome import MeasuredGoals
    from hexa_kinematics.goal_stream import GoalStream
    from hexa_kinematics.motion import MotionLimits

    stream = GoalStream(G, MotionLimits(), 500.0)
    mg = MeasuredGoals(stream, G)
    goal = (TARGET.position, TARGET.quaternion)
    published = mg.events(stream.pose_goal(0.0, *goal), 0.0)
    assert [e.status for e in published] == [GoalStatusCode.ACTIVE]
    t, ends = 0.0, []
    while stream.moving:
        t += 0.002
        sp = stream.tick(t)
        ends += mg.drive_state(sp.angles, t)  # perfect drives: measured = setpoint
        ends += mg.events(sp.events, t) + mg.check(t)
    ends += mg.drive_state(stream.angles, t + 0.002)
    assert [(e.goal_id, e.status) for e in ends] == [("pose-1", GoalStatusCode.SUCCEEDED)]
    assert ends[0].text.startswith("reached: measured 0.0000 mm")
    # the controller leaves ENABLED during the next goal: ABORTED, and the stream halts
    mg.controller("ENABLED: enabled", t)
    mg.events(stream.pose_goal(t, FAR.position, FAR.quaternion), t)
    stream.tick(t + 0.002)
    out = mg.controller("FAULT: following error", t + 0.004)
    assert [e.status for e in out] == [GoalStatusCode.ABORTED] and not stream.moving
    assert "the controller is FAULT" in mg.refusal()
