"""Round trip: record a live run of the suite, read it back with rosbags and mcap_ros2.

Each in its own process, over DDS on localhost, with a ROS_DOMAIN_ID of this test:
- hil_bridge (``test/helpers/bridge_with_sim.py``) with the bridge's own CAN recording
  (``record:=true``), the C target in a process of its own on a ``hexa_ipc`` channel, and a CAN
  monitor: a third process on the channel that keeps every frame (what the bus carried),
  opened before the target's and the bridge's buses and closed after them;
- the controller and ik_service nodes;
- a listener: an independent subscriber of every recorded topic (raw: the same CDR bytes the
  recorder gets; a few lines of rclpy, not the recorder's code), subscribed before the recorder
  starts;
- the standalone recorder, for every topic of the suite.
This test enables the controller, sends goals on /hexa/goal_pose, disables, stops every process
with SIGINT (publishers first, then the recorder, then the listener), then checks that every
message of both bags decodes with rosbags and mcap_ros2 and that the bags hold what was
published:

- goals and goal statuses: exactly (but see freezes below), and the statuses agree with
  ik_service's own counters
  (goals accepted, rejected, reached). They are all sent after the recorder hears every publisher
  process (its per-topic counters on /diagnostics) and the goal publisher sees its subscription;
- the 500 Hz streams, markers and diagnostics: byte for byte what the listener received, no
  message missing or doubled. The recorder starts after the listener has messages on every
  stream, and it first has to find each topic's type in the graph, so what was published before
  its subscriptions matched is missing from the bag: unavoidable, and only at the start. At the
  end the publishers stop first, so the recorder gets every message. Its own diagnostics are the
  exception: the first ones may reach it before they reach the listener, and they reach it inside
  its own DDS participant without the CDR end padding (same message, 1-3 bytes shorter);
- in mid-run, the only loss accepted is of messages published while the recorder's process was
  frozen (a gap of > 100 ms in its receive times; 330 ms freezes were seen here on an overloaded
  machine, and SIGSTOP for 450 ms reproduces them): a frozen subscriber's shared-memory port
  fills in about 250 ms of the suite's traffic, and the publishers' KEEP_LAST 10 histories
  cannot resend what was dropped after that. The test prints the freezes and such losses, and
  fails if they exceed a tenth of a stream. The same holds for the listener;
- CAN: the bag's tx frames are exactly the frames the bridge put on the bus (monitor); its rx
  frames are the target's frames (monitor, same bus timestamps) from the first one that arrived
  after the bridge opened its bus (target_sim starts first in the helper) to the last one before
  the bridge closed it (target_sim stops after the bridge): a contiguous run, no gap.
"""

from __future__ import annotations

import itertools
import json
import os
import pickle
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import yaml
from actionlib_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Path as PathMsg
from procs import stop
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rosproc import Client, session
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool
from visualization_msgs.msg import MarkerArray

import hexa_kinematics as hk
from hexa_hil_bridge import protocol as p
from hexa_recording.can_record import TOPIC_RX, TOPIC_TX

HELPER = Path(__file__).resolve().parent / "helpers" / "bridge_with_sim.py"
DOMAIN_ID = 20 + (os.getpid() + 89) % 80
TARGET_IDS = set(p.ID_FEEDBACK) | {p.ID_STATUS, p.ID_EFFORT}
HOST_IDS = {p.ID_HEARTBEAT, *p.ID_COMMAND}

#: the recorded topics: the suite's (recorder_node.DEFAULT_TOPICS without /hexa/can/*, which the
#: bridge publishes only with publish_can_frames; CAN goes into the bridge's own bag) + markers
TOPICS: dict[str, Any] = {
    "/hexa/goal_pose": PoseStamped,
    "/hexa/goal_path": PathMsg,  # nobody publishes it: recorded with 0 messages
    "/hexa/drive_setpoints": JointState,
    "/hexa/drive_commands": JointState,
    "/hexa/drive_states": JointState,
    "/hexa/platform_pose": PoseStamped,
    "/hexa/goal_status": GoalStatus,
    "/hexa/markers": MarkerArray,
    "/diagnostics": DiagnosticArray,
}
STREAMS = [
    "/hexa/drive_setpoints",
    "/hexa/drive_commands",
    "/hexa/drive_states",
    "/hexa/platform_pose",
    "/hexa/markers",
    "/diagnostics",
]

#: bridge_with_sim.py with ROS arguments for its node (it takes none itself: rclpy.init gets
#: them; the node's own parameter_overrides keep theirs); its --monitor process keeps the bus.
LAUNCH = """
import json, runpy, sys
import rclpy
helper, channel, frames_out, ros = sys.argv[1], sys.argv[2], sys.argv[3], json.loads(sys.argv[4])
_init = rclpy.init
def init(*a, **k):
    k["args"] = [helper, "--ros-args", *ros]
    return _init(*a, **k)
rclpy.init = init
sys.argv = [helper, "--channel", channel, "--max-seconds", "150", "--monitor", frames_out]
runpy.run_path(helper, run_name="__main__")
"""


#: the independent subscriber: raw subscriptions, EventsExecutor (the cheapest executor here);
#: prints "listening" once every stream has delivered, pickles (receive time, bytes) on SIGINT
LISTENER = """
import importlib, json, pickle, signal, sys, time
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
out, topics, streams = sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3])
sys.setswitchinterval(0.0002)
rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
stop = []
signal.signal(signal.SIGINT, lambda *_: stop.append(1))
node = rclpy.create_node("record_roundtrip_listener")
got = {t: [] for t in topics}
qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
for topic, type_name in topics.items():
    pkg, _, name = type_name.split("/")
    cls = getattr(importlib.import_module(pkg + ".msg"), name)
    node.create_subscription(cls, topic, lambda data, out=got[topic]: out.append(
        (time.time_ns(), data)), qos, raw=True)
ex = EventsExecutor()
ex.add_node(node)
ready = False
while not stop:
    ex.spin_once(timeout_sec=0.05)
    if not ready and all(got[t] for t in streams):
        ready = True
        print("listening", flush=True)
with open(out, "wb") as f:
    pickle.dump(got, f)
ex.shutdown()
node.destroy_node()
rclpy.try_shutdown()
"""


def type_name(msg_type: Any) -> str:
    return f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"


def stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def stream_key(topic: str, msg: Any) -> tuple[str, int]:
    """(publisher group, stamp): unique per message within a group, increasing."""
    if topic == "/diagnostics":
        return ",".join(s.name for s in msg.status), stamp_ns(msg.header.stamp)
    if topic == "/hexa/markers":
        return "", stamp_ns(msg.markers[0].header.stamp)
    return "", stamp_ns(msg.header.stamp)


def pose_goal(x: float, y: float, z: float) -> PoseStamped:
    m = PoseStamped()
    m.header.frame_id = "hexa_base"
    m.pose.position.x, m.pose.position.y, m.pose.position.z = x, y, z
    m.pose.orientation.w = 1.0
    return m


class Live(Client):
    """The test's own node: goal statuses (raw), decoded diagnostics, the goal publisher."""

    def __init__(self, base: Client) -> None:
        super().__init__(base.node, base.executor, base.procs, base.logs)
        node = self.node
        self.raw_status: list[tuple[int, bytes]] = []  # (receive time, CDR)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(
            GoalStatus,
            "/hexa/goal_status",
            lambda data: self.raw_status.append((time.time_ns(), data)),
            qos,
            raw=True,
        )
        self.diag: dict[str, dict[str, str]] = {}
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)
        self.goal_pub = node.create_publisher(PoseStamped, "/hexa/goal_pose", 10)
        self.goals: list[tuple[int, PoseStamped]] = []  # (publish time, goal)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            self.diag[s.name] = {kv.key: kv.value for kv in s.values}

    def value(self, status: str, key: str) -> str:
        return self.diag.get(status, {}).get(key, "")

    def statuses(self) -> list[GoalStatus]:
        return [deserialize_message(b, GoalStatus) for _t, b in self.raw_status]

    def send_goal(self, goal: PoseStamped) -> str:
        """Publish a goal; returns the id ik_service gave it (from its ACTIVE or REJECTED)."""
        before = len(self.statuses())
        self.goals.append((time.time_ns(), goal))
        self.goal_pub.publish(goal)
        self.wait(lambda: len(self.statuses()) > before, "a goal status")
        return str(self.statuses()[before].goal_id.id)

    def wait_status(self, goal_id: str, status: int) -> None:
        self.wait(
            lambda: any(s.goal_id.id == goal_id and s.status == status for s in self.statuses()),
            f"goal {goal_id} status {status}",
            detail=lambda: [(s.goal_id.id, s.status, s.text) for s in self.statuses()],
        )


def read_bag_both_ways(
    path: Path,
) -> tuple[dict[str, list[tuple[int, bytes, Any]]], dict[str, str]]:
    """Every message of ``path``: decoded strictly by rosbags and by mcap_ros2, which must agree
    (message by message). Returns topic -> [(log time, CDR bytes, mcap_ros2 message)] and the
    ``hexa`` metadata record."""
    by_rosbags: dict[str, list[Any]] = {}
    with AnyReader([path]) as bag:
        counts = {c.topic: c.msgcount for c in bag.connections}
        for conn, _t, raw in bag.messages():
            by_rosbags.setdefault(conn.topic, []).append(bag.deserialize(raw, conn.msgtype))
    assert {t: len(v) for t, v in by_rosbags.items()} == {t: n for t, n in counts.items() if n}
    out: dict[str, list[tuple[int, bytes, Any]]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None, f"{path} was not finished (no summary)"
        for _s, ch, m, msg in reader.iter_decoded_messages(log_time_order=True):
            out.setdefault(ch.topic, []).append((m.log_time, m.data, msg))
        meta = {r.name: dict(r.metadata) for r in reader.iter_metadata()}
    assert {t: len(v) for t, v in out.items()} == {t: len(v) for t, v in by_rosbags.items()}
    for topic, msgs in out.items():  # the two readers decode the same contents
        for (_t, _raw, a), b in zip(msgs, by_rosbags[topic], strict=True):
            stamp = getattr(getattr(a, "header", None), "stamp", None)
            if stamp is not None:
                assert (stamp.sec, stamp.nanosec) == (b.header.stamp.sec, b.header.stamp.nanosec)
    assert "rosbag2" in meta and "hexa" in meta
    return out, meta["hexa"]


def same_cdr(recorded: bytes, heard: bytes, group: str) -> bool:
    """The same bytes. The recorder's own diagnostics reach it inside its DDS participant, where
    Fast DDS hands over the payload without the CDR end padding (to 4 bytes) that the same
    message has in another process: for them, equal up to that padding."""
    if recorded == heard or group != "hexa/recorder":
        return recorded == heard
    short, long_ = sorted((recorded, heard), key=len)
    pad = long_[len(short) :]
    return long_.startswith(short) and len(pad) < 4 and pad == b"\x00" * len(pad)


#: a gap this long in a subscriber's receive times, while 2,000 msgs/s stream, is a freeze of its
#: process (seen here: 330 ms on an overloaded machine)
FREEZE_NS = 100_000_000
#: a stamp precedes the publication by up to this (drive states: the CAN receive time), and a
#: receive time follows it
SLACK_NS = 50_000_000


def freezes(receive_times: list[int]) -> list[tuple[int, int]]:
    """The (start, end) of every gap longer than FREEZE_NS in a subscriber's receive times."""
    t = sorted(receive_times)
    return [(a, b) for a, b in zip(t, t[1:], strict=False) if b - a > FREEZE_NS]


def in_freeze(t: int, frozen: list[tuple[int, int]]) -> bool:
    """Published (stamp ``t``, or sent or received at ``t``) while the subscriber was frozen.
    Samples sent to a frozen process fill its shared-memory port (512 samples, a quarter of a
    second of the suite's traffic); what comes after is dropped, and the publishers' KEEP_LAST 10
    histories cannot resend it. That is unavoidable for any subscriber, and the only loss this
    test accepts in mid-run."""
    return any(a - SLACK_NS <= t <= b + SLACK_NS for a, b in frozen)


def compare_stream(
    topic: str,
    bag: list[bytes],
    live: list[bytes],
    msg_type: Any,
    bag_frozen: list[tuple[int, int]],
    live_frozen: list[tuple[int, int]],
    bag_gaps: str = "",
) -> dict[str, tuple[int, int, int, int, int]]:
    """The bag against the listener, per publisher group: no duplicates, and from the bag's
    first message of a group on exactly the same messages (same bytes), except those published
    while the recorder (lost) or the listener (unheard) was frozen. Returns group -> (messages in
    the bag, missed before the recorder's subscription, missed at the end, lost, unheard).
    ``bag_gaps`` (the recorder's longest pauses) goes into the message of a loss."""
    groups: dict[str, tuple[dict[int, bytes], dict[int, bytes]]] = {}
    for side, blobs in ((0, bag), (1, live)):
        for blob in blobs:
            group, stamp = stream_key(topic, deserialize_message(blob, msg_type))
            d = groups.setdefault(group, ({}, {}))[side]
            assert stamp not in d, f"{topic} [{group}]: message at {stamp} twice"
            d[stamp] = bytes(blob)
    result = {}
    for group, (b, v) in groups.items():
        assert b and v, f"{topic} [{group}]: {len(b)} recorded, {len(v)} heard"
        first, last = min(b), max(b)
        if group == "hexa/recorder":  # its first ones may reach the recorder before the listener
            first = max(first, min(v))
        extra = {s for s in b if s >= first} - set(v)
        unheard = {s for s in extra if in_freeze(s, live_frozen)}
        assert extra == unheard, f"{topic} [{group}]: {len(extra)} recorded, never published"
        window = {s for s in v if first <= s <= last}
        missing = window - set(b)
        lost = {s for s in missing if in_freeze(s, bag_frozen)}
        assert missing == lost, (
            f"{topic} [{group}]: {len(missing - lost)} of {len(window)} lost while the recorder "
            f"ran ({len(lost)} more while it was frozen); stamps of the lost (ns): "
            f"{sorted(missing - lost)[:10]}; {bag_gaps}"
        )
        same = window & set(b)
        assert all(same_cdr(b[s], v[s], group) for s in same), f"{topic} [{group}]: differ"
        result[group] = (
            len(b), sum(s < first for s in v), sum(s > last for s in v), len(lost), len(unheard)
        )  # fmt: skip
    return result


def test_record_a_live_run_and_read_it_back(tmp_path: Path) -> None:
    channel = f"hexa_rt_{os.getpid()}"
    can_bag, bag, frames_file = tmp_path / "can_bag", tmp_path / "bag", tmp_path / "frames.json"
    heard = tmp_path / "listener.pickle"
    # The supervision is relaxed for 2 shared cores (as bridge_with_sim relaxes the target's
    # watchdog): this test is about recording; test_controller_realtime is about timing. Seven
    # processes share the 2 cores here, and in the machine's slow phase the controller's loop
    # falls behind and faults (following error 0.24-0.38 rad, feedback older than 50 ms; CI
    # stop 20, and 4 of 4 runs here; also on feedback stale for 25 cycles right after the
    # enable). So goals end when their setpoints do (confirm_arrival off), and a fault is
    # reported, not failed: what the suite does is recorded here all the same.
    bridge_args = ["-p", "record:=true", "-p", f"record_path:={can_bag}",
                   "-p", "silent_cycles:=50"]  # fmt: skip
    topics = "[" + ", ".join(f"'{t}'" for t in TOPICS) + "]"
    types = json.dumps({t: type_name(m) for t, m in TOPICS.items()})
    cmds = {
        "bridge+target": [sys.executable, "-c", LAUNCH, str(HELPER), channel, str(frames_file),
                          json.dumps(bridge_args)],
        "controller": [sys.executable, "-m", "hexa_controller.controller_node", "--ros-args",
                       "-p", "diagnostics_period:=0.2", "-p", "feedback_max_age:=0.05",
                       "-p", "feedback_stale_cycles:=25", "-p", "enable_timeout:=3.0"],
        "ik_service": [sys.executable, "-m", "hexa_kinematics.ik_service_node", "--ros-args",
                       "-p", "diagnostics_period:=0.2", "-p", "confirm_arrival:=false"],
        "listener": [sys.executable, "-c", LISTENER, str(heard), types, json.dumps(STREAMS)],
    }  # fmt: skip
    recorder = [sys.executable, "-m", "hexa_recording.recorder_node", "--ros-args",
                "-p", f"path:={bag}", "-p", "stem:=run", "-p", f"topics:={topics}",
                "-p", "diagnostics_period:=0.2"]  # fmt: skip
    g = hk.Geometry.default()
    home = g.home_pose().position
    with session(tmp_path, cmds, DOMAIN_ID, "record_roundtrip_test") as base:
        live = Live(base)
        live.wait(lambda: "listening" in live.logs["listener"].read_text(), "the listener")
        env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_LOG_DIR=str(tmp_path / "ros_log"),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")  # fmt: skip
        live.logs["recorder"] = tmp_path / "recorder.out"
        with open(live.logs["recorder"], "w") as out:  # session() stops it too, by its PID
            live.procs["recorder"] = subprocess.Popen(
                recorder, stdout=out, stderr=subprocess.STDOUT, env=env
            )
        # Subscribed is not enough: DDS matches each subscription with each publisher in its own
        # time (seconds on a loaded machine). Wait until the recorder hears every stream (each
        # publisher process: bridge, controller, ik_service) and the goal publisher sees it.
        live.wait(
            lambda: (
                live.value("hexa/recorder", "waiting_for") == ""
                and len(live.value("hexa/recorder", "topics").split(",")) == len(TOPICS)
                and all(int(live.value("hexa/recorder", f"received {t}") or 0) > 0 for t in STREAMS)
                and live.goal_pub.get_subscription_count() >= 3
            ),  # ik_service, listener, recorder
            "the recorder to hear every stream",
            detail=lambda: live.diag.get("hexa/recorder"),
        )
        live.spin(1.0)  # margin for the publishers that have not sent yet (goal statuses)
        live.wait(
            lambda: (
                # (FAULT: its heartbeat watchdog fired in a stall of the bridge's process at
                # start-up; the controller's enable resets the bridge and the target first)
                live.value("hexa/hil_bridge", "target_state") in ("IDLE", "FAULT")
                and live.value("hexa/controller", "state") == "DISABLED"
                and live.value("hexa/ik_service", "goals_accepted") == "0"
            ),
            "bridge, target, controller and ik_service up",
            detail=lambda: live.diag,
        )
        live.spin(0.5)
        # Drive it: enable (the controller enables the target), two goals there and back, one
        # unreachable goal, disable.
        # (a stall of a process can refuse the enable, for feedback not fresh within the
        # enable_timeout: the right answer, tried again; any other refusal fails)
        for _ in range(5):
            res = live.call(SetBool, "/hexa/controller/enable", SetBool.Request(data=True))
            if res.success:
                break
            assert "no fresh feedback" in res.message, res.message
            live.wait(lambda: live.value("hexa/controller", "state") == "DISABLED", "DISABLED")
        assert res.success, res.message
        live.wait(
            lambda: (
                (
                    live.value("hexa/controller", "state") == "ENABLED"
                    and live.value("hexa/hil_bridge", "target_state") == "ENABLED"
                )
                or live.value("hexa/controller", "state") == "FAULT"
            ),  # (reported below)
            "controller and target ENABLED",
            detail=lambda: live.diag,
        )
        there = live.send_goal(pose_goal(home[0] + 0.01, home[1] - 0.005, home[2] + 0.005))
        live.wait_status(there, GoalStatus.SUCCEEDED)
        back = live.send_goal(pose_goal(*home))
        live.wait_status(back, GoalStatus.SUCCEEDED)
        bad = live.send_goal(pose_goal(0.0, 0.0, 0.33))
        live.wait_status(bad, GoalStatus.REJECTED)
        live.spin(0.3)
        # This test is about the recording: a controller that faulted on this loaded 2-core
        # machine (its loop runs here on feedback up to 50 ms old, see the relaxed supervision
        # above) still leaves a complete recording to check, so a fault is reported, not failed.
        # The diagnostics read here can be up to a period old: a fault in that time makes the
        # disable answer "nothing to disable (FAULT)", so the end state is DISABLED or FAULT.
        if live.value("hexa/controller", "state") == "ENABLED":
            res = live.call(SetBool, "/hexa/controller/enable", SetBool.Request(data=False))
            assert res.success, res.message
        live.wait(
            lambda: live.value("hexa/controller", "state") in ("DISABLED", "FAULT"),
            "DISABLED (or FAULT)",
            detail=lambda: live.diag.get("hexa/controller"),
        )
        faulted = live.value("hexa/controller", "state") == "FAULT"
        if faulted:
            print("controller faulted during the run:", live.value("hexa/controller", "reason"))
        live.wait(lambda: live.value("hexa/ik_service", "goals_reached") == "2", "ik counters")
        ik_counts = {k: int(live.value("hexa/ik_service", f"goals_{k}")) for k in
                     ("accepted", "rejected", "reached", "preempted")}  # fmt: skip
        # Stop cleanly, each with SIGINT: the publishers first, then the recorder, the listener.
        for name in ("controller", "ik_service", "bridge+target", "recorder", "listener"):
            stop(live.procs[name])
            live.spin(0.3)
        for name, proc in live.procs.items():
            # Each ended by itself on SIGINT, not killed after hanging. The nodes that run with
            # rclpy's signal handler (bridge_with_sim, run_node) can exit 1: SIGINT's shutdown
            # can race EventsExecutor.spin_once, which then raises a RuntimeError; their finally
            # blocks still run (the bridge's bag is checked below). The recorder and the
            # listener handle SIGINT themselves and must exit 0.
            log = live.logs[name].read_text()[-3000:]
            assert proc.returncode is not None and proc.returncode >= 0, f"{name}: {log}"
            if name in ("recorder", "listener"):
                assert proc.returncode == 0, f"{name}: {log}"
        logs = {name: path.read_text() for name, path in live.logs.items()}
        raw_status = list(live.raw_status)
        goals = list(live.goals)
    with open(heard, "rb") as f:
        heard_by: dict[str, list[tuple[int, bytes]]] = pickle.load(f)
    raw_live = {t: [raw for _t, raw in v] for t, v in heard_by.items()}

    # ---- the topic bag
    files = sorted(bag.glob("*.mcap"))
    assert [f.name for f in files] == ["run_0.mcap"], files
    recorded, meta = read_bag_both_ways(files[0])
    assert set(recorded) <= set(TOPICS) and "/hexa/goal_path" not in recorded
    raw_bag = {t: [raw for _t, raw, _m in recorded.get(t, [])] for t in TOPICS}
    # Freezes of the recorder's or the listener's process, from their receive times while the
    # streams flowed (see in_freeze).
    bag_times = [t for topic in STREAMS for t, _r, _m in recorded[topic]]
    live_times = [t for topic in STREAMS for t, _r in heard_by[topic]]
    start_ns = max(min(t for t, _r, _m in recorded[s]) for s in STREAMS[:4])
    end_ns = min(max(t for t, _r, _m in recorded[s]) for s in STREAMS[:4])
    bag_frozen = freezes([t for t in bag_times if start_ns <= t <= end_ns])
    live_frozen = freezes([t for t in live_times if start_ns <= t <= end_ns])
    inside = sorted(t for t in bag_times if start_ns <= t <= end_ns)
    gaps = sorted(itertools.pairwise(inside), key=lambda ab: ab[0] - ab[1])[:5]
    bag_gaps = "the recorder's longest receive gaps (ms, from ns): " + ", ".join(
        f"{(b - a) / 1e6:.0f} from {a}" for a, b in gaps
    )
    print(f"freezes (ms): recorder {[(b - a) // 1_000_000 for a, b in bag_frozen]}, "
          f"listener {[(b - a) // 1_000_000 for a, b in live_frozen]}")  # fmt: skip

    # goals: exactly what this test published, in order (unless the recorder was frozen)
    def xyz(m: PoseStamped) -> tuple[float, float, float]:
        return m.pose.position.x, m.pose.position.y, m.pose.position.z

    got_goals = [xyz(m) for _t, _r, m in recorded["/hexa/goal_pose"]]
    sent = [(t, xyz(m)) for t, m in goals]
    assert got_goals == [g for t, g in sent if g in got_goals or not in_freeze(t, bag_frozen)]
    # goal statuses: what ik_service counted, what this test and the listener received, and
    # the bag (all of them unless the recorder was frozen when one came)
    heard_status = [b for _t, b in raw_status]
    assert raw_live["/hexa/goal_status"] == heard_status
    decoded = [deserialize_message(b, GoalStatus) for b in heard_status]
    codes = [m.status for m in decoded]
    assert codes.count(GoalStatus.ACTIVE) == ik_counts["accepted"] == 2, codes
    assert codes.count(GoalStatus.SUCCEEDED) == ik_counts["reached"] == 2, codes
    assert codes.count(GoalStatus.REJECTED) == ik_counts["rejected"] == 1, codes
    assert ik_counts["preempted"] == 0 and len(codes) == 5, codes
    expected = [b for t, b in raw_status if b in raw_bag["/hexa/goal_status"]
                or not in_freeze(t, bag_frozen)]  # fmt: skip
    assert raw_bag["/hexa/goal_status"] == expected
    # the streams: byte for byte what was published from the recorder's first message on
    report = {}
    for topic in STREAMS:
        report[topic] = compare_stream(
            topic, raw_bag[topic], raw_live[topic], TOPICS[topic], bag_frozen, live_frozen,
            bag_gaps,
        )  # fmt: skip
    print(json.dumps(report, indent=1))
    for topic, groups in report.items():
        for group, (n, _head, tail, lost, _unheard) in groups.items():
            assert n > 50 or topic in ("/hexa/markers", "/diagnostics"), (topic, n)
            # at the end nothing is missing but the recorder's own last diagnostics (published
            # while it was shutting down or after its subscription was gone)
            assert tail == 0 or group == "hexa/recorder", (topic, group, tail)
            assert lost <= n // 10, (topic, group, lost, n)  # a freeze, not a recorder's habit
    # the driven part of the run is inside the recording: the motion is in the setpoints
    q = [m.position for _t, _r, m in recorded["/hexa/drive_setpoints"]]
    q_home = hk.inverse(g, g.home_pose())
    assert max(abs(a - b) for row in q for a, b in zip(row, q_home, strict=True)) > 0.01
    assert faulted or any(
        any(e != 0.0 for e in m.effort) for _t, _r, m in recorded["/hexa/drive_commands"]
    )
    assert meta["recorder"] == "hexa_recording recorder"
    assert yaml.safe_load(meta["geometry"]) == g.to_mapping()
    assert "kp:" in meta["controller_config"]
    # The live nodes' own parameters, as the recorder read them from each node (regress uses
    # them): the values this test gave them, not the defaults.
    from hexa_bringup.regress import read_bag, recorded_parameters

    _recs, all_meta = read_bag(files[0])
    ctrl = recorded_parameters(all_meta, "/controller")
    assert ctrl["feedback_max_age"] == 0.05 and ctrl["feedback_stale_cycles"] == 25, ctrl
    assert ctrl["kp"] == [165.0] * 6, ctrl
    ik = recorded_parameters(all_meta, "/ik_service")
    assert ik["diagnostics_period"] == 0.2 and ik["angular_velocity"] == 0.5, ik
    assert recorded_parameters(all_meta, "/hil_bridge")["silent_cycles"] == 50

    # ---- the CAN bag against the bus
    can_files = sorted(can_bag.glob("*.mcap"))
    assert len(can_files) == 1, can_files
    can_recorded, can_meta = read_bag_both_ways(can_files[0])
    assert can_meta["dbc_sha256"] and can_meta["protocol_version"] == str(p.PROTOCOL_VERSION)
    assert yaml.safe_load(can_meta["geometry"]) == g.to_mapping()
    assert can_meta["controller_config"] == meta["controller_config"]
    bus = json.loads(frames_file.read_text())
    assert {f[0] for f in bus} <= TARGET_IDS | HOST_IDS
    bus_tx = [(i, d) for i, d, _t in bus if i in HOST_IDS]
    bus_rx = [(i, d, t) for i, d, t in bus if i in TARGET_IDS]

    def frames(topic: str, with_stamp: bool) -> list[tuple[Any, ...]]:
        out = []
        for _t, _r, m in can_recorded[topic]:
            assert m.is_rx == (topic == TOPIC_RX) and m.dlc == len(m.data)
            frame = (m.id, bytes(m.data).hex())
            out.append((*frame, stamp_ns(m.header.stamp)) if with_stamp else frame)
        return out

    # tx: every frame the bridge sent, in order (the monitor bus outlives the bridge's)
    tx = frames(TOPIC_TX, with_stamp=False)
    assert tx == bus_tx, (len(tx), len(bus_tx))
    # commanded while enabled (a controller that faulted early on a stalled machine commanded
    # less: the recording of what it did send is checked all the same, above and below)
    assert faulted or sum(i in p.ID_COMMAND for i, _d in tx) > 500
    # rx: a contiguous run of what the target sent, with the same bus timestamps
    rx = frames(TOPIC_RX, with_stamp=True)
    start = bus_rx.index(rx[0])
    assert bus_rx[start : start + len(rx)] == rx, "rx frames missing, doubled or reordered"
    head, tail = start, len(bus_rx) - start - len(rx)
    # what the target sent before the bridge opened its bus, and after it closed it: how much
    # is how fast the processes started and stopped (printed), not what the recording holds
    summary = next(ln for ln in logs["bridge+target"].splitlines() if "hexa_target:" in ln)
    assert f"frames sent {len(bus_rx)}," in summary, summary  # the monitor saw them all
    print(f"CAN: tx {len(tx)}, rx {len(rx)} (+{head} before, +{tail} after the bridge's bus)")
