"""``recorder``: records topics, as serialized bytes, into rosbag2-compatible MCAP files.

Each topic's type is taken from the graph (retried until a publisher appears); the subscription
is raw (``raw=True``: the CDR bytes go straight into the file), with the publishers' reliability
(best effort if any publisher is). ``log_time`` is the receive time; ``publish_time`` is the
receive time too, because rclpy's EventsExecutor cannot pass the message info (DDS source
timestamp) to a callback. Parameters: ``topics``, ``path`` (output directory), ``max_bytes``,
``max_seconds``, ``compression``, ``stem``, ``geometry_file`` and ``controller_config`` (the run
metadata: geometry and gains, see :mod:`hexa_hil_bridge.run_metadata`; empty: the installed
package files). A recording failure is logged and reported on ``/diagnostics`` (ERROR) and the
node keeps running; the diagnostics also count the messages received per topic
(``received <topic>``). SIGINT/SIGTERM finish the file. The file format is in
:mod:`hexa_hil_bridge.mcap_writer`.
"""

from __future__ import annotations

import importlib
import signal
import sys
import time
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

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

PARAMETERS: dict[str, Any] = {
    "topics": DEFAULT_TOPICS,
    "path": "bags",
    "stem": "",
    "max_bytes": 0,
    "max_seconds": 0.0,
    "compression": "zstd",
    "diagnostics_period": 1.0,
    "geometry_file": "",
    "controller_config": "",
}


def get_message(type_name: str) -> Any:
    """The Python class of ``pkg/msg/Type``."""
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _qos_name(value: Any) -> str:
    return str(getattr(value, "name", value)).lower()


class RecorderNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        for name, default in PARAMETERS.items():
            self.declare_parameter(name, default)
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
                "recorder": "hexa_hil_bridge recorder",
                "topics": ",".join(self.wanted),
                "ros_distro": "jazzy",
                "hexa_hil_bridge_version": __version__,
                **mechanism,
                **{f"param.{k}": str(gp(k).value) for k in sorted(PARAMETERS)},
            },
        )
        self.subs: dict[str, Any] = {}
        self.received: dict[str, int] = {}  # per topic: shows which publishers it hears
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._reported_error = False
        self._guard(self.writer.start)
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
        received = self.received
        received[topic] = 0

        def on_message(data: bytes) -> None:
            # rclpy's EventsExecutor cannot deliver the message info (DDS source timestamp) to
            # a callback (SystemError): the send time is not available here, so publish_time is
            # the receive time too.
            now = time.time_ns()
            received[topic] += 1
            self._guard(self.writer.write, topic, data, now, now)

        self.subs[topic] = self.create_subscription(msg_type, topic, on_message, qos, raw=True)
        self.get_logger().info(f"recording {topic} ({type_name})")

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
            **{f"received {t}": str(n) for t, n in sorted(self.received.items())},
        }
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self.diag_pub.publish(msg)

    def close(self) -> None:
        try:
            self.writer.close()
        except RecorderError as exc:
            self.get_logger().error(str(exc))


def main(args: list[str] | None = None) -> int:
    sys.setswitchinterval(0.0002)
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {"now": False}

    def on_signal(signum: int, frame: Any) -> None:
        stop["now"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node = RecorderNode()
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok() and not stop["now"]:
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
