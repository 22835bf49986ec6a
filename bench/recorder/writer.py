"""Part 1 of bench.recorder: McapBagWriter throughput on realistic serialized messages."""

from __future__ import annotations

import math
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hexa_recording.can_record import canframe_cdr
from hexa_recording.mcap_writer import McapBagWriter, message_definition

from .report import fmt, spread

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
