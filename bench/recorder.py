"""Recorder benchmark: ``python -m bench.recorder`` (a command, not a test).

Three parts (``--parts writer,dds,suite``; all by default):

``writer``
    :class:`~hexa_recording.mcap_writer.McapBagWriter` throughput in messages/s for realistic
    serialized messages: JointState with 6 axes, CanFrame, PoseStamped, DiagnosticArray (a
    bridge-sized status), and the suite's mix (per second: 4,100 CanFrames, 1,500 JointStates, 500
    PoseStamped, 4 DiagnosticArrays). The messages follow a smooth trajectory and no 1 MiB
    chunk holds the same message twice, so zstd sees realistic data. References in the same
    process and with the same loop: the bare ``mcap`` Writer with the same chunk size and
    compression, and writing the raw bytes to a file. Goal (issue 6): >= 100k msgs/s with zstd.
``dds``
    End-to-end: the real recorder process (``python -m hexa_recording.recorder_node``) records
    one topic that a publisher process fills with pre-serialized JointStates at a fixed rate
    (reliable, depth 1000, as fast as it can at rate 0). Reports the messages published, the
    messages in the bag (received = written), the loss, and the CPU of both processes while
    publishing. Reference at the maximum rate: a bare subscriber with the recorder's subscription
    QoS on rclpy's EventsExecutor that only counts (what rclpy's fastest executor can take).
``suite``
    The extra CPU the recorder costs the running suite: bridge + target_sim
    (``test/helpers/bridge_with_sim.py``), ``controller`` and ``ik_service`` run for
    ``--suite-seconds``, first alone, then with the recorder recording every topic, then with the
    recorder and the bridge's own CAN recording (``record:=true``). The controller is enabled
    (``/hexa/controller/enable``, which enables the target) and holds the home pose, so the
    bridge sends its command frames (``--no-enable``: leave it disabled). For 2 shared cores the
    supervision is relaxed: the bridge's ``silent_cycles`` 50, the controller's
    ``feedback_max_age`` 50 ms for 25 cycles (a scheduling hiccup must not end a run in a fault;
    the data rates are the same). The CPU of each process comes from ``/proc/<pid>/stat``
    (utime + stime) over the window, in % of one core. The machine's other load over the window
    (the CPU time of every other live process, from its ``/proc/<pid>/stat``: a lower bound) is
    reported too.

Every figure is repeated (``--repeats``) and reported as median [min-max], since the machine is
shared. ``--json FILE`` writes everything. The command exits 1 when the writer misses its goal
(on its best repeat, for JointState, CanFrame and the suite mix).
DDS stays on this machine: the loopback profile (``hexa_runtime.dds``) and ``--domain-id``
(default 42).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from bench.common import REPO, module_cmd, subprocess_env, write_json
from hexa_recording.can_record import canframe_cdr
from hexa_recording.mcap_writer import McapBagWriter, message_definition
from hexa_runtime.ros_main import stop_process as stop

GOAL_MSGS_PER_S = 100_000.0
CLK_TCK = os.sysconf("SC_CLK_TCK")
JOINTS = ["drive_a1", "drive_b1", "drive_a2", "drive_b2", "drive_a3", "drive_b3"]
T0_NS = 1_700_000_000_000_000_000
#: distinct samples per message type: more than one 1 MiB chunk holds, so that no chunk
#: contains the same message twice (zstd would find the repeat and flatter the figures)
N_SAMPLES = {"JointState": 4096, "CanFrame": 32768, "PoseStamped": 16384, "DiagnosticArray": 1024}
SEQUENCE = 32768

TYPES = {
    "JointState": ("/hexa/drive_states", "sensor_msgs/msg/JointState"),
    "CanFrame": ("/hexa/can/rx", "hexa_msgs_py/msg/CanFrame"),
    "PoseStamped": ("/hexa/platform_pose", "geometry_msgs/msg/PoseStamped"),
    "DiagnosticArray": ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
}
#: messages per second of each type in the running suite (500 Hz; CAN: 3,050 rx + 1,050 tx)
SUITE_MIX = {"CanFrame": 4100, "JointState": 1500, "PoseStamped": 500, "DiagnosticArray": 4}
#: the topics of the suite the recorder finds in the graph (without publish_can_frames)
SUITE_TOPICS = 8


# --------------------------------------------------------------------------------------------
# Sample messages (serialized CDR)
# --------------------------------------------------------------------------------------------


def samples(kind: str, n: int = 0) -> list[bytes]:
    """``n`` distinct serialized messages of ``kind`` (0: :data:`N_SAMPLES`), along a smooth
    500 Hz trajectory."""
    from rclpy.serialization import serialize_message

    n = n or N_SAMPLES[kind]
    out: list[bytes] = []
    for i in range(n):
        t = i * 0.002
        sec, nsec = 1_700_000_000 + i // 500, (i % 500) * 2_000_000
        if kind == "CanFrame":
            pos = int(1e5 * math.sin(t)) & 0xFFFFFFFF
            data = pos.to_bytes(4, "little") + bytes([i % 256, i % 7, 0x10, (i * 13) % 256])
            out.append(canframe_cdr(T0_NS + i * 328_000, 0x181 + i % 6, data, is_rx=True))
            continue
        if kind == "JointState":
            from sensor_msgs.msg import JointState

            m: Any = JointState()
            m.name = list(JOINTS)
            m.position = [0.3 * math.sin(t + k) + k for k in range(6)]
            m.velocity = [0.3 * math.cos(t + k) for k in range(6)]
            m.effort = [0.8 * math.sin(3 * t + k) for k in range(6)]
        elif kind == "PoseStamped":
            from geometry_msgs.msg import PoseStamped

            m = PoseStamped()
            m.header.frame_id = "hexa_base"
            m.pose.position.x, m.pose.position.y = 0.01 * math.sin(t), 0.01 * math.cos(t)
            m.pose.position.z = 0.21 + 0.001 * math.sin(2 * t)
            m.pose.orientation.z, m.pose.orientation.w = math.sin(t / 2), math.cos(t / 2)
        elif kind == "DiagnosticArray":
            from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

            m = DiagnosticArray()
            s = DiagnosticStatus(name="hexa/hil_bridge", hardware_id="can", message="target OK")
            keys = [
                "active", "mode_request", "commanding", "bridge_faults", "fault_reasons",
                "target_state", "target_faults", "target_rejected_frames", "target_tec",
                "target_rec", "target_boot_count", "tx_frames", "rx_frames", "rx_feedback",
                "rx_malformed", "rx_host_ids", "rx_counter_errors", "rx_implausible",
                "rx_error_frames", "commands_rejected", "cycles", "cycles_without_feedback",
                "late_feedback", "states_published", "tx_bits", "rx_bits", "tx_frames_per_s",
                "rx_frames_per_s", "bus_load_percent", "loop_overruns", "tx_errors",
                "rx_handler_errors", "recording_error",
            ]  # fmt: skip
            s.values = [KeyValue(key=k, value=str(i * (j + 1))) for j, k in enumerate(keys)]
            m.status = [s]
        else:
            raise ValueError(f"unknown message kind {kind!r}")
        m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
        out.append(bytes(serialize_message(m)))
    return out


def sequence(kinds: dict[str, int], length: int = SEQUENCE) -> list[tuple[str, bytes]]:
    """(topic, data) pairs interleaved in the proportions of ``kinds`` (name -> weight)."""
    pools = {k: samples(k) for k in kinds}
    total = sum(kinds.values())
    seq: list[tuple[str, bytes]] = []
    credit = dict.fromkeys(kinds, 0.0)
    used = dict.fromkeys(kinds, 0)
    while len(seq) < length:  # smooth interleaving (largest remainder first)
        for k, w in kinds.items():
            credit[k] += w / total
        k = max(credit, key=lambda name: credit[name])
        credit[k] -= 1.0
        seq.append((TYPES[k][0], pools[k][used[k] % len(pools[k])]))
        used[k] += 1
    return seq


# --------------------------------------------------------------------------------------------
# Part 1: the writer
# --------------------------------------------------------------------------------------------


def _time_bag(
    seq: list[tuple[str, bytes]], topics: dict[str, str], n: int, directory: Path, compression: str
) -> tuple[float, int]:
    w = McapBagWriter(directory, "bench", compression=compression, run_metadata={"bench": "1"})
    for topic, type_name in topics.items():
        w.add_topic(topic, type_name)  # reads the .msg files: outside the timing
    w.start()
    write, m = w.write, len(seq)
    t = time.perf_counter()
    for i in range(n):
        topic, data = seq[i % m]
        stamp = T0_NS + i * 1000
        write(topic, data, stamp, stamp)
    w.close()
    dt = time.perf_counter() - t
    return dt, w.files[0].stat().st_size


def _time_bare(
    seq: list[tuple[str, bytes]], topics: dict[str, str], n: int, directory: Path, compression: str
) -> tuple[float, int]:
    from mcap.writer import CompressionType, Writer

    comp = {"zstd": CompressionType.ZSTD, "none": CompressionType.NONE}[compression]
    path = directory / "bare.mcap"
    defs = {t: message_definition(ty) for t, ty in topics.items()}
    with open(path, "wb") as f:
        wr = Writer(f, chunk_size=1 << 20, compression=comp)
        wr.start(profile="ros2", library="bench")
        channels = {}
        for topic, type_name in topics.items():
            schema = defs[topic].encode()
            sid = wr.register_schema(name=type_name, encoding="ros2msg", data=schema)
            channels[topic] = wr.register_channel(topic, message_encoding="cdr", schema_id=sid)
        add, m = wr.add_message, len(seq)
        t = time.perf_counter()
        for i in range(n):
            topic, data = seq[i % m]
            stamp = T0_NS + i * 1000
            add(channel_id=channels[topic], log_time=stamp, data=data, publish_time=stamp,
                sequence=i)  # fmt: skip
        wr.finish()
        dt = time.perf_counter() - t
    return dt, path.stat().st_size


def _time_raw(
    seq: list[tuple[str, bytes]], topics: dict[str, str], n: int, directory: Path, compression: str
) -> tuple[float, int]:
    path = directory / "raw.bin"
    with open(path, "wb") as f:
        write, m = f.write, len(seq)
        t = time.perf_counter()
        for i in range(n):
            _topic, data = seq[i % m]
            stamp = T0_NS + i * 1000  # noqa: F841 - the same loop work as the others
            write(data)
        f.flush()
        dt = time.perf_counter() - t
    return dt, path.stat().st_size


VARIANTS: dict[str, tuple[Callable[..., tuple[float, int]], str]] = {
    "McapBagWriter zstd": (_time_bag, "zstd"),
    "McapBagWriter none": (_time_bag, "none"),
    "bare mcap Writer zstd": (_time_bare, "zstd"),
    "raw bytes to a file": (_time_raw, "none"),
}


def spread(values: Sequence[float]) -> dict[str, float]:
    return {
        "median": statistics.median(values),
        "min": min(values),
        "max": max(values),
        "n": len(values),
    }


def fmt(s: dict[str, float], scale: float = 1.0, digits: int = 0) -> str:
    return (
        f"{s['median'] * scale:,.{digits}f} "
        f"[{s['min'] * scale:,.{digits}f}-{s['max'] * scale:,.{digits}f}]"
    )


def bench_writer(n: int, repeats: int, tmp: Path) -> dict[str, Any]:
    workloads: dict[str, dict[str, int]] = {k: {k: 1} for k in TYPES}
    workloads["suite mix"] = dict(SUITE_MIX)
    results: dict[str, Any] = {}
    print(f"\n== writer: {n:,} messages per run, {repeats} repeats, median [min-max] msgs/s")
    header = f"{'messages':16s} " + " ".join(f"{v:>27s}" for v in VARIANTS)
    print(header + f" {'bag/bare':>9s} {'B/msg zstd':>10s}")
    for name, kinds in workloads.items():
        seq = sequence(kinds)
        topics = {TYPES[k][0]: TYPES[k][1] for k in kinds}
        rates: dict[str, list[float]] = {v: [] for v in VARIANTS}
        sizes: dict[str, int] = {}
        count = max(1000, n // 4) if name == "DiagnosticArray" else n  # 1.4 kB each
        for _ in range(repeats):
            for variant, (fn, compression) in VARIANTS.items():  # interleaved: same noise
                d = Path(tempfile.mkdtemp(dir=tmp))
                dt, size = fn(seq, topics, count, d, compression)
                rates[variant].append(count / dt)
                sizes[variant] = size
                for f in d.iterdir():
                    f.unlink()
                d.rmdir()
        bag, bare = rates["McapBagWriter zstd"], rates["bare mcap Writer zstd"]
        ratio = [a / b for a, b in zip(bag, bare, strict=True)]
        row: dict[str, Any] = {
            "messages": count,
            "mean_message_bytes": sum(len(d) for _t, d in seq) / len(seq),
            "rates": {v: spread(r) for v, r in rates.items()},
            "bag_over_bare": spread(ratio),
            "bytes_per_message_zstd": sizes["McapBagWriter zstd"] / count,
        }
        results[name] = row
        cells = " ".join(f"{fmt(row['rates'][v]):>27s}" for v in VARIANTS)
        print(
            f"{name:16s} {cells} {row['bag_over_bare']['median']:>8.2f}x"
            f" {row['bytes_per_message_zstd']:>10.1f}"
        )
    for name, row in results.items():
        print(f"  {name}: {row['mean_message_bytes']:.0f} B serialized")
    return results


# --------------------------------------------------------------------------------------------
# Processes
# --------------------------------------------------------------------------------------------


def ros_env(domain_id: int, log_dir: Path) -> dict[str, str]:
    from hexa_runtime.dds import use_loopback

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_LOG_DIR=str(log_dir))
    use_loopback(env)  # DDS on this machine only
    return env


def start(cmd: list[str], env: dict[str, str], log: Path) -> subprocess.Popen[Any]:
    with open(log, "wb") as out:
        return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env)


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process (all its threads), in seconds."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # fields 14 and 15 of stat(5)


def all_cpu_seconds() -> dict[int, float]:
    """utime + stime of every process, in seconds (not cutime: a child reaped in the window
    would add its whole life). Per-process times are exact; /proc/stat samples at the timer tick
    and under-counts the suite's 500 Hz loops (they sleep across the ticks)."""
    out: dict[int, float] = {}
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:  # gone meanwhile
            continue
        out[int(entry.name)] = (int(fields[11]) + int(fields[12])) / CLK_TCK
    return out


def others_cpu_seconds(before: dict[int, float], after: dict[int, float], ours: set[int]) -> float:
    """CPU time of every other process between two :func:`all_cpu_seconds` snapshots: a lower
    bound (a process that started in between counts whole, one that ended in between not)."""
    return sum(t - before.get(pid, 0.0) for pid, t in after.items() if pid not in ours)


def wait_for(pred: Callable[[], bool], what: str, timeout: float, procs: dict[str, Any]) -> None:
    end = time.monotonic() + timeout
    while not pred():
        for name, p in procs.items():
            if p.poll() is not None:
                raise RuntimeError(f"{name} exited with {p.returncode} while waiting for {what}")
        if time.monotonic() > end:
            raise RuntimeError(f"timed out waiting for {what}")
        time.sleep(0.05)


def bag_messages(directory: Path) -> list[tuple[str, int]]:
    """(topic, log_time) of every message of every .mcap file under ``directory``."""
    from mcap.reader import make_reader

    out: list[tuple[str, int]] = []
    for path in sorted(directory.glob("*.mcap")):
        with open(path, "rb") as f:
            for _s, ch, m in make_reader(f).iter_messages(log_time_order=False):
                out.append((ch.topic, m.log_time))
    return out


def recorder_cmd(path: Path, topics: list[str] | None = None) -> list[str]:
    cmd = [sys.executable, "-m", "hexa_recording.recorder_node", "--ros-args",
           "-p", f"path:={path}", "-p", "stem:=bench"]  # fmt: skip
    if topics:
        cmd += ["-p", "topics:=[" + ", ".join(f"'{t}'" for t in topics) + "]"]
    return cmd


# --------------------------------------------------------------------------------------------
# Part 2: recorder over DDS
# --------------------------------------------------------------------------------------------


DDS_QOS_DEPTH = 1000


def publisher_main(rate: float, seconds: float, topic: str) -> int:
    """The publisher process of the dds part: pre-serialized JointStates at ``rate`` (0: max).

    Prints ``start`` when it begins publishing, ``end`` when it stops, then a JSON line."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    data = samples("JointState")
    rclpy.init()
    node = rclpy.create_node("bench_recorder_publisher")
    qos = QoSProfile(depth=DDS_QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(JointState, topic, qos)
    end = time.monotonic() + 30.0
    while pub.get_subscription_count() == 0:
        if time.monotonic() > end:
            print(json.dumps({"error": "no subscriber"}), flush=True)
            return 3
        time.sleep(0.05)
    time.sleep(0.5)  # the subscription is fully matched
    print("start", flush=True)
    cpu0 = time.process_time()
    sent, m = 0, len(data)
    publish = pub.publish  # bytes: rclpy publishes them as they are (publish_raw)
    t0 = time.monotonic()
    while (now := time.monotonic()) - t0 < seconds:
        due = int((now - t0) * rate) if rate > 0 else sent + 200
        while sent < due:
            publish(data[sent % m])
            sent += 1
        if rate > 0:
            time.sleep(0.0005)
    elapsed = time.monotonic() - t0
    cpu = time.process_time() - cpu0
    print("end", flush=True)
    time.sleep(1.5)  # reliable delivery of the tail before the participant goes away
    print(json.dumps({"sent": sent, "seconds": elapsed, "cpu_seconds": cpu}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def counter_main(topic: str) -> int:
    """The reference subscriber of the dds part: the recorder's subscription (raw, reliable,
    depth 1000, EventsExecutor.spin_once, 0.2 ms switch interval), counting only."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    sys.setswitchinterval(0.0002)
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stopped = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stopped.update(now=True))
    node = rclpy.create_node("bench_recorder_counter")
    got = {"n": 0, "first": 0, "last": 0}

    def on_message(data: bytes) -> None:
        now = time.time_ns()
        if not got["n"]:
            got["first"] = now
        got["n"] += 1
        got["last"] = now

    qos = QoSProfile(depth=DDS_QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(JointState, topic, on_message, qos, raw=True)
    executor = EventsExecutor()
    executor.add_node(node)
    while not stopped["now"]:
        executor.spin_once(timeout_sec=0.1)
    span = (got["last"] - got["first"]) * 1e-9
    print(json.dumps({"received": got["n"], "span": span}), flush=True)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def dds_run(
    rate: float, seconds: float, subscriber: str, domain_id: int, d: Path
) -> dict[str, float]:
    """One publisher run against ``subscriber`` (``recorder`` or ``bare subscriber``)."""
    topic = "/bench/joint_states"
    d.mkdir()
    env = ros_env(domain_id, d / "ros_log")
    load = os.getloadavg()[0]
    me = module_cmd("recorder")
    env = subprocess_env(env)
    sub: subprocess.Popen[Any]
    if subscriber == "recorder":
        sub = start(recorder_cmd(d / "bag", [topic]), env, d / "recorder.out")
    else:
        sub = subprocess.Popen(
            [*me, "--counter", "--topic", topic], stdout=subprocess.PIPE, env=env, text=True
        )
    pub_cmd = [*me, "--publisher", "--rate", str(rate), "--dds-seconds", str(seconds),
               "--topic", topic]  # fmt: skip
    pub = subprocess.Popen(pub_cmd, stdout=subprocess.PIPE, env=env, text=True)
    assert pub.stdout is not None
    try:
        first = pub.stdout.readline().strip()
        if first != "start":
            raise RuntimeError(f"publisher: {first or pub.stdout.read()}")
        cpu0, t0 = cpu_seconds(sub.pid), time.monotonic()
        pub.stdout.readline()  # "end"
        # the subscriber's CPU over the publishing time, plus 0.5 s for what it still has queued
        time.sleep(0.5)
        sub_cpu = cpu_seconds(sub.pid) - cpu0
        wall = time.monotonic() - t0 - 0.5
        res = json.loads(pub.stdout.read().strip().splitlines()[-1])
        pub.wait(timeout=30)
    finally:
        if pub.poll() is None:
            stop(pub)
        stop(sub)
    if subscriber == "recorder":
        times = sorted(t for _t, t in bag_messages(d / "bag"))
        received = len(times)
        span = (times[-1] - times[0]) * 1e-9 if received > 1 else float("nan")
    else:
        assert sub.stdout is not None
        got = json.loads(sub.stdout.read().strip().splitlines()[-1])
        received, span = got["received"], got["span"]
    return {
        "published": res["sent"],
        "published_per_s": res["sent"] / res["seconds"],
        "received": received,
        "received_per_s": received / span if span > 0 else float("nan"),
        "lost": res["sent"] - received,
        "subscriber_cpu_percent": 100.0 * sub_cpu / wall,
        "publisher_cpu_percent": 100.0 * res["cpu_seconds"] / res["seconds"],
        "load1": load,
    }


def bench_dds(
    rates: list[float], seconds: float, repeats: int, domain_id: int, tmp: Path
) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    print(f"\n== recorder over DDS: JointState (reliable, depth {DDS_QOS_DEPTH}), {seconds:g} s "
          f"per run, {repeats} repeats, median [min-max]; 'received' = in the bag for the "
          "recorder")  # fmt: skip
    print(f"{'subscriber':16s} {'offered/s':>9s} {'published/s':>24s} {'received/s':>24s}"
          f" {'lost':>22s} {'subscriber CPU %':>18s} {'publisher CPU %':>18s}"
          f" {'load':>5s}")  # fmt: skip
    cases = [("recorder", r) for r in rates] + [("bare subscriber", r) for r in rates if r <= 0]
    for subscriber, rate in cases:
        runs = [
            dds_run(rate, seconds, subscriber, domain_id, tmp / f"dds_{subscriber[0]}{rate:g}_{r}")
            for r in range(repeats)
        ]
        row: dict[str, Any] = {"subscriber": subscriber, "offered_per_s": rate, "runs": runs}
        for key in runs[0]:
            row[key] = spread([x[key] for x in runs])
        rows.append(row)
        print(
            f"{subscriber:16s} {'max' if rate <= 0 else f'{rate:,.0f}':>9s}"
            f" {fmt(row['published_per_s']):>24s} {fmt(row['received_per_s']):>24s}"
            f" {fmt(row['lost']):>22s} {fmt(row['subscriber_cpu_percent'], digits=1):>18s}"
            f" {fmt(row['publisher_cpu_percent'], digits=1):>18s} {row['load1']['median']:>5.2f}",
            flush=True,
        )
    return rows


# --------------------------------------------------------------------------------------------
# Part 3: CPU cost in the running suite
# --------------------------------------------------------------------------------------------

#: runs test/helpers/bridge_with_sim.py with extra ROS arguments for its node (it takes none
#: of its own): rclpy.init gets them, the node's parameter_overrides keep theirs.
_BRIDGE_LAUNCH = """
import runpy, sys, rclpy
_init, _ros = rclpy.init, {ros!r}
def init(*a, **k):
    k["args"] = [sys.argv[0], "--ros-args", *_ros]
    return _init(*a, **k)
rclpy.init = init
sys.argv[0] = {helper!r}
runpy.run_path({helper!r}, run_name="__main__")
"""


#: enables the controller (and through it the target) as an operator would, then watches
#: /diagnostics; prints "enabled" once both report ENABLED, resets and enables again after a
#: fault, and on SIGINT prints a JSON line with the states seen. It runs in every configuration
#: and is not counted in the suite's CPU.
_ENABLER = """
import json, signal, time, rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import SetBool, Trigger
rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
stop = []
signal.signal(signal.SIGINT, lambda *_: stop.append(1))
node = rclpy.create_node("bench_enabler")
seen = {"hexa/controller": {}, "hexa/hil_bridge": {}}
last = {}
def on_diag(msg):
    for s in msg.status:
        if s.name in seen:
            v = {kv.key: kv.value for kv in s.values}
            st = v.get("state", v.get("target_state", "?"))
            seen[s.name][st] = seen[s.name].get(st, 0) + 1
            last[s.name] = st
node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
cli = node.create_client(SetBool, "/hexa/controller/enable")
reset = node.create_client(Trigger, "/hexa/controller/reset")
ex = SingleThreadedExecutor()
ex.add_node(node)
def spin(seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end and not stop:
        ex.spin_once(timeout_sec=0.05)
        if all(last.get(n) == "ENABLED" for n in seen):
            return True
    return False
answers, ok = [], False
end = time.monotonic() + 30
while not cli.service_is_ready() and time.monotonic() < end and not stop:
    ex.spin_once(timeout_sec=0.05)
for attempt in range(5):  # enabling gives up after 0.5 s without fresh feedback: retry
    fut = cli.call_async(SetBool.Request(data=True))
    while not fut.done() and time.monotonic() < end and not stop:
        ex.spin_once(timeout_sec=0.05)
    answers.append(fut.result().message if fut.done() else "no answer")
    if spin(3.0):
        ok = True
        break
print("enabled" if ok else f"not enabled: {answers} {last}", flush=True)
for n in seen:
    seen[n].clear()
recover, recoveries = [], 0  # after a FAULT (an overloaded machine): reset, enable again
while not stop:
    ex.spin_once(timeout_sec=0.1)
    if recover and recover[-1].done():
        if len(recover) == 1:
            recover.append(cli.call_async(SetBool.Request(data=True)))
        else:
            recover.clear()
            last["hexa/controller"] = "?"  # until the next diagnostics
    elif not recover and last.get("hexa/controller") == "FAULT":
        recoveries += 1
        recover.append(reset.call_async(Trigger.Request()))
print(json.dumps({"states_in_window": seen, "last": last, "attempts": len(answers),
                  "recoveries": recoveries}), flush=True)
ex.shutdown()
node.destroy_node()
rclpy.try_shutdown()
"""


def find_helper(explicit: Path | None) -> Path:
    if explicit is not None:
        return explicit
    helper = REPO / "test" / "helpers" / "bridge_with_sim.py"
    if helper.is_file():
        return helper
    raise SystemExit(f"bench.recorder: {helper} not found: give --helper")


def suite_cmds(helper: Path, seconds: float, bridge_record: Path | None) -> dict[str, list[str]]:
    # The supervision is relaxed for 2 shared cores (as bridge_with_sim relaxes the target's
    # watchdog), so that a scheduling hiccup does not end the run with a fault.
    ros = ["-p", "silent_cycles:=50"]
    if bridge_record is not None:
        ros += ["-p", "record:=true", "-p", f"record_path:={bridge_record}"]
    code = _BRIDGE_LAUNCH.format(ros=ros, helper=str(helper))
    bridge = [sys.executable, "-c", code, "--max-seconds", str(seconds + 120),
              "--channel", f"bench_rec_{os.getpid()}"]  # fmt: skip
    return {
        "bridge+target_sim": bridge,
        "controller": [
            *(sys.executable, "-m", "hexa_controller.controller_node", "--ros-args"),
            *("-p", "feedback_max_age:=0.05", "-p", "feedback_stale_cycles:=25"),
        ],
        "ik_service": [sys.executable, "-m", "hexa_kinematics.ik_service_node"],
    }


def _read(log: Path) -> str:
    return log.read_text(errors="replace") if log.exists() else ""


def suite_run(
    config: str,
    helper: Path,
    seconds: float,
    warmup: float,
    domain_id: int,
    d: Path,
    enable: bool = True,
) -> dict[str, Any]:
    d.mkdir()
    env = ros_env(domain_id, d / "ros_log")
    bridge_bag = d / "can_bag" if config == "recorder + bridge CAN recording" else None
    procs: dict[str, subprocess.Popen[Any]] = {}
    logs: dict[str, Path] = {}
    try:
        for name, cmd in suite_cmds(helper, seconds + warmup, bridge_bag).items():
            logs[name] = d / f"{name}.out"
            procs[name] = start(cmd, env, logs[name])
        if config != "suite alone":
            logs["recorder"] = d / "recorder.out"
            procs["recorder"] = start(recorder_cmd(d / "bag"), env, logs["recorder"])
        wait_for(lambda: "ready" in _read(logs["bridge+target_sim"]), "the bridge", 60, procs)
        if "recorder" in procs:
            wait_for(
                lambda: _read(logs["recorder"]).count("recording /") >= SUITE_TOPICS,
                f"the recorder to subscribe {SUITE_TOPICS} topics",
                60,
                procs,
            )
        if enable:
            time.sleep(1.0)  # the controller has discovered the bridge's services
            logs["enabler"] = d / "enabler.out"
            procs["enabler"] = start([sys.executable, "-c", _ENABLER], env, logs["enabler"])
            wait_for(lambda: "enabled" in _read(logs["enabler"]), "enabling", 60, procs)
            if "not enabled" in _read(logs["enabler"]):  # reported; the run goes on
                print(f"  {_read(logs['enabler']).strip()}", flush=True)
        time.sleep(warmup)
        load0 = os.getloadavg()[0]
        cpu0 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
        all0, t0, t0_ns = all_cpu_seconds(), time.monotonic(), time.time_ns()
        time.sleep(seconds)
        cpu1 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
        all1, wall, t1_ns = all_cpu_seconds(), time.monotonic() - t0, time.time_ns()
        load1 = os.getloadavg()[0]
        for name, p in procs.items():
            if p.poll() is not None:
                raise RuntimeError(f"{name} exited during the run: {_read(logs[name])[-2000:]}")
    finally:
        for p in procs.values():
            stop(p)
    cpu = {n: 100.0 * (cpu1[n] - cpu0[n]) / wall for n in procs}
    mine = {os.getpid(), *(p.pid for p in procs.values())}
    suite = sum(v for n, v in cpu.items() if n not in ("recorder", "enabler"))
    row: dict[str, Any] = {
        "config": config,
        "cpu_percent": cpu,
        "suite_cpu_percent": suite,
        "total_cpu_percent": suite + cpu.get("recorder", 0.0),
        "others_cpu_percent": 100.0 * others_cpu_seconds(all0, all1, mine) / wall,
        "load1_start": load0,
        "load1_end": load1,
    }
    if enable:
        tail = _read(logs["enabler"]).strip().splitlines()[-1]
        row["enabler"] = json.loads(tail) if tail.startswith("{") else tail
        last = row["enabler"].get("last", {}) if isinstance(row["enabler"], dict) else {}
        row["enabled_throughout"] = isinstance(row["enabler"], dict) and all(
            set(states) == {"ENABLED"} for states in row["enabler"]["states_in_window"].values()
        )
        ctrl = row["enabler"]["states_in_window"]["hexa/controller"] if isinstance(
            row["enabler"], dict) else {}  # fmt: skip
        row["enabled_share"] = ctrl.get("ENABLED", 0) / max(1, sum(ctrl.values()))
        row["enabled_at_end"] = all(v == "ENABLED" for v in last.values()) and bool(last)
    if "recorder" in procs:
        window = [t for _t, t in bag_messages(d / "bag") if t0_ns <= t <= t1_ns]
        row["recorded_per_s"] = len(window) / ((t1_ns - t0_ns) * 1e-9)
    if bridge_bag is not None:
        window = [t for _t, t in bag_messages(bridge_bag) if t0_ns <= t <= t1_ns]
        row["can_recorded_per_s"] = len(window) / ((t1_ns - t0_ns) * 1e-9)
    return row


SUITE_CONFIGS = ["suite alone", "with recorder", "recorder + bridge CAN recording"]


def bench_suite(
    helper: Path,
    seconds: float,
    warmup: float,
    repeats: int,
    domain_id: int,
    tmp: Path,
    enable: bool = True,
) -> dict[str, Any]:
    print(f"\n== CPU in the running suite: {seconds:g} s windows after {warmup:g} s warm-up, "
          f"{repeats} repeats (configurations interleaved), % of one core, "
          "median [min-max]")  # fmt: skip
    runs: dict[str, list[dict[str, Any]]] = {c: [] for c in SUITE_CONFIGS}
    for r in range(repeats):
        for k, config in enumerate(SUITE_CONFIGS):
            d = tmp / f"suite_{r}_{k}"
            row = suite_run(config, helper, seconds, warmup, domain_id, d, enable)
            runs[config].append(row)
            held = (
                f", controller ENABLED in {100 * row['enabled_share']:.0f} % of the diagnostics"
                if enable else ""
            )  # fmt: skip
            print(f"  run {r + 1}/{repeats} {config}: total {row['total_cpu_percent']:.1f} %"
                  f" (others on the machine {row['others_cpu_percent']:.1f} %,"
                  f" load {row['load1_start']:.2f}{held})", flush=True)  # fmt: skip
    names = ["bridge+target_sim", "controller", "ik_service", "recorder"]
    print(f"{'configuration':32s} " + " ".join(f"{n:>19s}" for n in names)
          + f" {'suite':>19s} {'total':>19s} {'others':>19s} {'recorded msgs/s':>22s}")  # fmt: skip
    summary: dict[str, Any] = {}
    for config, rows in runs.items():
        s: dict[str, Any] = {}
        for n in names:
            vals = [x["cpu_percent"][n] for x in rows if n in x["cpu_percent"]]
            if vals:
                s[n] = spread(vals)
        for key in ("suite_cpu_percent", "total_cpu_percent", "others_cpu_percent",
                    "recorded_per_s", "can_recorded_per_s", "load1_start",
                    "enabled_share"):  # fmt: skip
            vals = [x[key] for x in rows if key in x]
            if vals:
                s[key] = spread(vals)
        summary[config] = s
        cells = " ".join(f"{fmt(s[n], digits=1) if n in s else '-':>19s}" for n in names)
        rec = fmt(s["recorded_per_s"]) if "recorded_per_s" in s else "-"
        if "can_recorded_per_s" in s:
            rec += f" + CAN {s['can_recorded_per_s']['median']:,.0f}"
        print(
            f"{config:32s} {cells} {fmt(s['suite_cpu_percent'], digits=1):>19s}"
            f" {fmt(s['total_cpu_percent'], digits=1):>19s}"
            f" {fmt(s['others_cpu_percent'], digits=1):>19s} {rec:>22s}"
        )
    base = [x["total_cpu_percent"] for x in runs["suite alone"]]
    for config in SUITE_CONFIGS[1:]:
        extra = [
            x["total_cpu_percent"] - b for x, b in zip(runs[config], base, strict=True)
        ]  # paired by repeat: the runs of one repeat are back to back
        summary[config]["extra_cpu_percent"] = spread(extra)
        print(f"extra CPU, {config}: {fmt(spread(extra), digits=1)} % of one core"
              " (total minus the suite alone of the same repeat)")  # fmt: skip
    return {"summary": summary, "runs": runs}


# --------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="bench.recorder",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--parts", default="writer,dds,suite", help="comma-separated: writer,dds,suite")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of every measurement")
    ap.add_argument("--writer-messages", type=int, default=200_000, help="messages per writer run")
    ap.add_argument("--dds-rates", default="5000,20000,50000,0",
                    help="offered JointStates/s of the dds part (0: as fast as possible)",
                    )  # fmt: skip
    ap.add_argument("--dds-seconds", type=float, default=5.0, help="publishing time per dds run")
    ap.add_argument("--suite-seconds", type=float, default=15.0, help="CPU window per suite run")
    ap.add_argument("--warmup", type=float, default=3.0, help="s after start-up, before a window")
    ap.add_argument("--no-enable", action="store_true",
                    help="suite part: leave the controller disabled (no command frames)",
                    )  # fmt: skip
    ap.add_argument("--domain-id", type=int, default=42, help="ROS_DOMAIN_ID of the processes")
    ap.add_argument("--helper", type=Path, help="test/helpers/bridge_with_sim.py (default: found)")
    ap.add_argument("--dir", type=Path, help="keep the bags and logs here (default: a temp dir)")
    ap.add_argument("--quick", action="store_true", help="a short smoke run")
    ap.add_argument("--json", type=Path, help="write every figure to this file")
    ap.add_argument("--publisher", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--counter", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--rate", type=float, default=0.0, help=argparse.SUPPRESS)
    ap.add_argument("--topic", default="/bench/joint_states", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.publisher:
        return publisher_main(args.rate, args.dds_seconds, args.topic)
    if args.counter:
        return counter_main(args.topic)
    if args.quick:
        args.repeats, args.writer_messages = 1, 50_000
        args.dds_rates, args.dds_seconds = "5000,0", 2.0
        args.suite_seconds, args.warmup = 4.0, 2.0
    parts = {p.strip() for p in args.parts.split(",") if p.strip()}
    unknown = parts - {"writer", "dds", "suite"}
    if unknown:
        ap.error(f"unknown parts: {', '.join(sorted(unknown))}")
    helper = find_helper(args.helper) if "suite" in parts else None
    load = os.getloadavg()
    print(
        f"bench.recorder: Python {sys.version.split()[0]}, {os.cpu_count()} CPUs, load average "
        f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, {time.strftime('%Y-%m-%d %H:%M')}"
    )
    results: dict[str, Any] = {"load_average_start": load, "args": {
        k: str(v) for k, v in vars(args).items()}}  # fmt: skip
    ok = True
    with tempfile.TemporaryDirectory(prefix="hexa_bench_recorder_") as tmpdir:
        tmp = args.dir if args.dir is not None else Path(tmpdir)
        tmp.mkdir(parents=True, exist_ok=True)
        if "writer" in parts:
            results["writer"] = bench_writer(args.writer_messages, args.repeats, tmp)
            for name in ("JointState", "CanFrame", "suite mix"):
                # the best repeat, as every benchmark here (docs/performance.md): noise only slows
                got = results["writer"][name]["rates"]["McapBagWriter zstd"]["max"]
                if got < GOAL_MSGS_PER_S:
                    ok = False
                    print(f"GOAL MISSED: {name}: best {got:,.0f} msgs/s < {GOAL_MSGS_PER_S:,.0f}")
        if "dds" in parts:
            rates = [float(r) for r in args.dds_rates.split(",") if r.strip()]
            results["dds"] = bench_dds(rates, args.dds_seconds, args.repeats, args.domain_id, tmp)
        if "suite" in parts:
            assert helper is not None
            results["suite"] = bench_suite(
                helper,
                args.suite_seconds,
                args.warmup,
                args.repeats,
                args.domain_id,
                tmp,
                enable=not args.no_enable,
            )
    load = os.getloadavg()
    results["load_average_end"] = load
    print(f"load average at the end: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    if args.json:
        write_json(args.json, results)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
