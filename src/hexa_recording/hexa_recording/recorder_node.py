"""``recorder``: records topics, as serialized bytes, into rosbag2-compatible MCAP files.

Each topic's type is taken from the graph (retried until a publisher appears); the subscription
is raw (``raw=True``: the CDR bytes go straight into the file), with the publishers' reliability
(best effort if any publisher is). ``log_time`` is the receive time (the DDS receive timestamp
of the message info); ``publish_time`` is the send time (its source timestamp).

The messages are not taken by an executor: rclpy's EventsExecutor cannot pass the message info
to a callback, and the SingleThreadedExecutor takes one message per wait. :meth:`RecorderNode.spin`
waits on the recorded topics' subscriptions itself and, when one is ready, takes every message
it holds (``take_message``, which returns the bytes and the info). The node's timers and
parameter services run on a SingleThreadedExecutor in the same thread, between two waits, so the
writer is only ever used from that one thread.

Parameters: ``topics``, ``path`` (output directory), ``max_bytes``, ``max_seconds``,
``compression``, ``stem``, ``geometry_file`` and ``controller_config`` (the run metadata:
geometry and gains, see :mod:`hexa_recording.run_metadata`; empty: the installed package
files), ``parameters_of`` (nodes whose parameters are read over their parameter services
once each appears, and written as ``parameters:<node>`` metadata records) and
``take_period`` (s between two takes: messages gather meanwhile and are stamped with their DDS
receive time, so batching costs no accuracy; 0: take each as it comes). A recording
failure is logged and reported on ``/diagnostics`` (ERROR) and the node keeps running; the
diagnostics also count the messages received per topic (``received <topic>``). SIGINT/SIGTERM
finish the file. The file format is in :mod:`hexa_recording.mcap_writer`.
"""

from __future__ import annotations

import importlib
import json
import signal
import sys
import time
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.type_support import check_is_valid_msg_type

from hexa_runtime.params import Param, declare_parameters

from . import __version__
from .mcap_writer import McapBagWriter, QosEntry, RecorderError
from .run_metadata import mechanism_metadata

DEFAULT_TOPICS = [
    "/hexa/goal_pose",
    "/hexa/goal_path",
    "/hexa/goal_trajectory",
    "/hexa/controller/requests",
    "/hexa/drive_setpoints",
    "/hexa/drive_commands",
    "/hexa/drive_states",
    "/hexa/platform_pose",
    "/hexa/goal_status",
    "/diagnostics",
    "/hexa/can/rx",
    "/hexa/can/tx",
]

PARAMETERS: dict[str, Param] = {
    "topics": Param(
        DEFAULT_TOPICS,
        "topics to record; each is subscribed once it has a publisher (its type from the graph)",
    ),
    "path": Param("bags", "output directory"),
    "stem": Param("", "file name stem, files <path>/<stem>_<index>.mcap (empty: hexa_<time>)"),
    "max_bytes": Param(0, "rotate at this file size (0: never)", "bytes"),
    "max_seconds": Param(0.0, "rotate after this long (0: never)", "s"),
    "compression": Param("zstd", "chunk compression: zstd, lz4 or none"),
    "diagnostics_period": Param(1.0, "period of /diagnostics", "s"),
    "geometry_file": Param("", "geometry YAML for the run metadata (empty: hexa_kinematics')"),
    "controller_config": Param("", "controller file for the run metadata (empty: installed)"),
    "parameters_of": Param(
        ["/ik_service", "/controller", "/hil_bridge"],
        "nodes whose parameters are written as parameters:<node> metadata records",
    ),
    "take_period": Param(
        0.005, "sleep between two takes: messages gather meanwhile (0: each as it comes)", "s",
        (0.0, 0.1),
    ),
}  # fmt: skip


#: a take with at least this many messages is followed by the next one at once (no take_period)
BATCH = 64


def get_message(type_name: str) -> Any:
    """The Python class of ``pkg/msg/Type``."""
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _qos_name(value: Any) -> str:
    return str(getattr(value, "name", value)).lower()


class RecorderNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        declare_parameters(self, PARAMETERS)
        gp = self.get_parameter
        self.wanted = [str(t) for t in gp("topics").value]
        stem = str(gp("stem").value) or time.strftime("hexa_%Y%m%d-%H%M%S")
        mechanism, warnings = mechanism_metadata(
            str(gp("geometry_file").value), str(gp("controller_config").value)
        )
        for warning in warnings:  # metadata never stops the recording
            self.get_logger().warning(warning)
        self.writer = McapBagWriter(
            str(gp("path").value),
            stem,
            max_bytes=int(gp("max_bytes").value),
            max_seconds=float(gp("max_seconds").value),
            compression=str(gp("compression").value),
            run_metadata={
                "recorder": "hexa_recording recorder",
                "topics": ",".join(self.wanted),
                "ros_distro": "jazzy",
                "hexa_recording_version": __version__,
                **mechanism,
                **{f"param.{k}": str(gp(k).value) for k in sorted(PARAMETERS)},
            },
        )
        self.subs: dict[str, _Recorded] = {}
        self._wait_set: Any = None
        self.received: dict[str, int] = {}  # per topic: shows which publishers it hears
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._reported_error = False
        self._guard(self.writer.start)
        for notice in self.writer.notices:  # recovered files, existing files kept
            self.get_logger().warning(notice)
        # The live nodes' parameters, read once each appears: parameters:<node> records.
        self.parameter_nodes = [str(n) for n in gp("parameters_of").value if str(n)]
        self.take_period = float(gp("take_period").value)
        self.parameters_recorded: list[str] = []
        self._param_clients: dict[str, AsyncParameterClient] = {}
        self._param_pending: set[str] = set()
        self.create_timer(0.2, self._tick)
        self.create_timer(float(gp("diagnostics_period").value), self._publish_diag)
        self._tick()

    def _guard(self, fn: Any, *args: Any) -> None:
        try:
            fn(*args)
        except RecorderError as exc:
            self.get_logger().error(str(exc))
            self._publish_diag()

    def _tick(self) -> None:
        if self.writer.failed:
            return
        missing = [t for t in self.wanted if t not in self.subs]
        if missing:
            types = dict(self.get_topic_names_and_types())
            for topic in missing:
                if topic in types and types[topic]:
                    self._subscribe(topic, types[topic][0])
        self._guard(self.writer.poll)
        self._fetch_parameters()

    # ------------------------------------------------------------------ node parameters
    def _fetch_parameters(self) -> None:
        waiting = [
            n
            for n in self.parameter_nodes
            if n not in self.parameters_recorded and n not in self._param_pending
        ]
        if not waiting:
            return
        present = {
            (ns.rstrip("/") + "/" + name) for name, ns in self.get_node_names_and_namespaces()
        }
        for node in waiting:
            if node not in present:
                continue
            client = self._param_clients.get(node)
            if client is None:
                client = self._param_clients[node] = AsyncParameterClient(self, node)
            if not client.services_are_ready():
                continue
            self._param_pending.add(node)
            client.list_parameters().add_done_callback(
                lambda f, node=node: self._got_parameter_names(node, f)
            )

    def _got_parameter_names(self, node: str, future: Any) -> None:
        try:
            names = sorted(future.result().result.names)
        except Exception as exc:  # noqa: BLE001 - the node went away: try again later
            self.get_logger().warning(f"parameters of {node}: {exc!r}")
            self._param_pending.discard(node)
            return
        self._param_clients[node].get_parameters(names).add_done_callback(
            lambda f: self._got_parameter_values(node, names, f)
        )

    def _got_parameter_values(self, node: str, names: list[str], future: Any) -> None:
        self._param_pending.discard(node)
        try:
            values = future.result().values
        except Exception as exc:  # noqa: BLE001
            self.get_logger().warning(f"parameters of {node}: {exc!r}")
            return
        record = {}
        for name, value in zip(names, values, strict=False):
            v = parameter_value_to_python(value)
            record[name] = json.dumps(v.tolist() if hasattr(v, "tolist") else v)
        self._guard(self.writer.add_metadata, f"parameters:{node}", record)
        self.parameters_recorded.append(node)
        self.get_logger().info(f"recorded the {len(record)} parameters of {node}")

    def _subscribe(self, topic: str, type_name: str) -> None:
        infos = self.get_publishers_info_by_topic(topic)
        offered = [
            QosEntry(
                reliability=_qos_name(i.qos_profile.reliability),
                durability=_qos_name(i.qos_profile.durability),
                history=_qos_name(i.qos_profile.history),
                depth=int(i.qos_profile.depth),
            )
            for i in infos
        ] or [QosEntry()]
        best_effort = any(q.reliability == "best_effort" for q in offered)
        qos = QoSProfile(
            depth=1000,
            reliability=(
                ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE
            ),
        )
        try:
            self.writer.add_topic(topic, type_name, offered)
        except RecorderError as exc:
            self.get_logger().error(str(exc))
            self._publish_diag()
            return
        msg_type = get_message(type_name)
        self.received[topic] = 0
        # A bare rcl subscription, not Node.create_subscription: no executor may take from it
        # (spin() does, with the message info).
        check_is_valid_msg_type(msg_type)  # also imports its type support
        with self.handle:
            handle = _rclpy.Subscription(self.handle, msg_type, topic, qos.get_c_qos_profile())
        self.subs[topic] = _Recorded(topic, msg_type, handle)
        self._wait_set = None  # rebuilt with the new subscription
        self.get_logger().info(f"recording {topic} ({type_name})")

    def take(self, timeout: float) -> int:
        """Wait up to ``timeout`` s for a message on any recorded topic, then write every
        message the ready subscriptions hold. Returns the number written."""
        subs = list(self.subs.values())
        if not subs:
            time.sleep(timeout)
            return 0
        if self._wait_set is None:
            self._wait_set = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, self.context.handle)
        ws = self._wait_set
        ws.clear_entities()
        for sub in subs:
            ws.add_subscription(sub.handle)
        ws.wait(int(timeout * 1e9))
        ready = set(ws.get_ready_entities("subscription"))
        n = 0
        write, received = self.writer.write, self.received
        for sub in subs:
            if sub.handle.pointer not in ready:
                continue
            while True:
                taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    break
                data, info = taken
                # log_time: when DDS received it (the message info), so that taking messages in
                # batches (take_period) does not shift it; publish_time: the source timestamp.
                # An rmw that gives either as 0 gets the time of the take instead.
                now = int(info.get("received_timestamp") or 0) or time.time_ns()
                sent = int(info.get("source_timestamp") or 0) or now
                received[sub.topic] += 1
                n += 1
                try:
                    write(sub.topic, data, now, sent)
                except RecorderError as exc:
                    self.get_logger().error(str(exc))
                    self._publish_diag()
        return n

    def spin(self, should_stop: Any, executor: Any = None) -> None:
        """Record until ``should_stop()``: take the messages that have arrived, then sleep
        ``take_period``; run the node's timers and parameter services (on ``executor``, default
        a new SingleThreadedExecutor) between two takes, every 50 ms or so."""
        own = executor is None
        if own:
            executor = SingleThreadedExecutor(context=self.context)
            executor.add_node(self)
        period = self.take_period
        try:
            next_spin = 0.0
            while not should_stop() and self.context.ok():
                taken = self.take(0.02)
                now = time.monotonic()
                if now >= next_spin:
                    executor.spin_once(timeout_sec=0.0)
                    next_spin = now + 0.05
                if period > 0.0 and taken < BATCH:
                    # Let messages gather: one wake-up then takes many (the wake-up, not the
                    # message, is most of the cost at the suite's rates). A big batch means a
                    # high rate: then no sleep, the subscriptions' queues must not fill up.
                    time.sleep(period)
        finally:
            if own:
                executor.remove_node(self)
                executor.shutdown()

    def _publish_diag(self) -> None:
        w = self.writer
        status = DiagnosticStatus()
        status.name = "hexa/recorder"
        status.hardware_id = "recorder"
        if w.failed:
            status.level = DiagnosticStatus.ERROR
            status.message = str(w.error)
        else:
            status.level = DiagnosticStatus.OK
            status.message = "recording"
        values = {
            "file": str(w.current_file or (w.files[-1] if w.files else "")),
            "files": str(len(w.files)),
            "messages": str(w.message_count),
            "dropped": str(w.dropped),
            "topics": ",".join(sorted(self.subs)),
            "waiting_for": ",".join(t for t in self.wanted if t not in self.subs),
            "parameters_recorded": ",".join(self.parameters_recorded),
            **{f"received {t}": str(n) for t, n in sorted(self.received.items())},
        }
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self.diag_pub.publish(msg)

    def close(self) -> None:
        """Finish the file and release the subscriptions (before destroy_node)."""
        try:
            self.writer.close()
        except RecorderError as exc:
            self.get_logger().error(str(exc))
        for sub in self.subs.values():
            sub.handle.destroy_when_not_in_use()
        self.subs.clear()
        self._wait_set = None


class _Recorded:
    """One recorded topic: its name, message class and bare rcl subscription."""

    __slots__ = ("topic", "msg_type", "handle")

    def __init__(self, topic: str, msg_type: Any, handle: Any) -> None:
        self.topic, self.msg_type, self.handle = topic, msg_type, handle


def main(args: list[str] | None = None) -> int:
    from hexa_runtime.dds import use_loopback

    sys.setswitchinterval(0.0002)
    use_loopback()  # DDS on this machine only, unless HEXA_DDS=network
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {"now": False}

    def on_signal(signum: int, frame: Any) -> None:
        stop["now"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node = RecorderNode()
    try:
        node.spin(lambda: stop["now"])
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
