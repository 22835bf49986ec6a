"""``all_in_one``: any subset of the suite's nodes in one process (for installs without launch).

::

    all_in_one [--nodes ik_service,controller,hil_bridge,target_sim,recorder]
               [--interface hexa_ipc] [--channel hexa] [--record-path DIR] [--separate-loops]
               [--ros-args ...]

The nodes are the same classes their own executables run (``ik_service``, ``controller``,
``hil_bridge``, ``recorder``); ``target_sim`` is the simulated target (not a ROS node). On a bus
that reaches other processes (``hexa_ipc``, the default, or SocketCAN) it runs as a process of
its own, the C firmware's executable at SCHED_FIFO 60 where permitted, started and stopped with
the suite, as a real board is its own computer. A python-can ``virtual`` bus only connects buses
of one process, so there the target runs here, on a thread of its own (the C firmware through
ctypes) (the runner then
uses :class:`~hexa_hil_bridge.fast_virtual.FastVirtualBus`: the same bus without a deepcopy per
frame). Leave ``target_sim`` out of ``--nodes`` to drive a target started elsewhere (a real
board on ``--interface socketcan --channel can0``).

How it runs (docs/architecture.md §3): when hil_bridge and controller both run here, one thread
drives the bridge, the controller and ik_service's setpoint stream in a fixed order every cycle
(:class:`~hexa_runtime.host_cycle.HostCycle`: read → setpoint → update → write, as
ros2_control does) instead of their own deadline threads; ``--separate-loops`` keeps each node's
own threads and DDS between them. Each node has its own ``EventsExecutor``, driven with
``spin_once`` in a loop on a thread of its own (``spin_<node>``), so one node's callbacks never
queue behind another's; ``EventsExecutor.spin()`` runs no callbacks here and
``MultiThreadedExecutor`` stalls with timers plus subscriptions, so neither is used. The
recorder is the exception: it takes its messages itself (``RecorderNode.spin``, on its
``spin_recorder`` thread), which is how it gets each message's send time. The
fixed-rate loops are the nodes' own deadline threads, not executor timers;
``sys.setswitchinterval(SWITCH_INTERVAL)`` (50 µs). ``--ros-args`` (e.g. ``--params-file``) apply
to every node by its name, as with separate processes. Nodes added by the caller
(:meth:`Suite.add_node`) share one executor spun by :meth:`Suite.spin` / :meth:`Suite.spin_once`.
SIGINT/SIGTERM stop the loop; nodes are torn down in reverse order (the bridge last but the
target: commands stop before the target does).
"""

from __future__ import annotations

import argparse
import dataclasses
import signal
import sys
import threading
from collections.abc import Sequence
from typing import Any

from .errors import BringupError

NODE_NAMES = ("ik_service", "controller", "hil_bridge", "target_sim", "recorder")
DEFAULT_NODES = ("ik_service", "controller", "hil_bridge", "target_sim")
SWITCH_INTERVAL = 0.00005  #: s, sys.setswitchinterval of the all-in-one process


class SuiteError(BringupError, ValueError):
    """The requested set of nodes or the bus is invalid (the message says what is allowed)."""


def parse_nodes(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in NODE_NAMES]
    if unknown or not names:
        allowed = ", ".join(NODE_NAMES)
        what = unknown or "empty list"
        raise SuiteError(f"--nodes {text!r}: unknown {what}; choose from {allowed}")
    return names


class Suite:
    """The nodes of one process, one executor. ``params`` = {node name: {param: value}}."""

    def __init__(
        self,
        nodes: Sequence[str] = DEFAULT_NODES,
        *,
        interface: str = "virtual",
        channel: str = "hexa",
        params: dict[str, dict[str, Any]] | None = None,
        target_command_timeout: float | None = None,
        target_args: Sequence[str] = (),
        payload: tuple[float, Sequence[float]] | None = None,
        ros_args: Sequence[str] | None = None,
        executor_per_node: bool = True,
        host_cycle: bool = True,
    ) -> None:
        self.names = tuple(nodes)
        #: one HostCycle thread for bridge + controller (+ ik_service), when both are here
        self.use_host_cycle = host_cycle and {"hil_bridge", "controller"} <= set(self.names)
        self.host_cycle: Any = None
        self.executor_per_node = executor_per_node
        for n in self.names:
            if n not in NODE_NAMES:
                raise SuiteError(f"unknown node {n!r}; choose from {', '.join(NODE_NAMES)}")
        if interface == "virtual" and "hil_bridge" in self.names and "target_sim" not in self.names:
            raise SuiteError(
                "a virtual CAN bus only reaches this process: run target_sim here too "
                "(add it to --nodes), or use --interface socketcan"
            )
        self.interface, self.channel = interface, channel
        self.params = params or {}
        self.target_command_timeout = target_command_timeout
        self.target_args = list(target_args)  #: more target_sim options (its own process only)
        #: (kg, centre of mass in hexa_platform [m]): a point payload really on the simulated
        #: platform (target_sim's mechanism) and what ik_service is told (payload_* parameters)
        self.payload = payload
        if payload is not None:
            mass, com = float(payload[0]), [float(c) for c in payload[1]]
            self.target_args += ["--payload-kg", repr(mass), "--payload-com", *map(repr, com)]
            ik = dict(self.params.get("ik_service", {}))
            ik.setdefault("payload_mass", mass)
            ik.setdefault("payload_com", com)
            self.params = {**self.params, "ik_service": ik}
        self.ros_args = list(ros_args or [])
        self.nodes: dict[str, Any] = {}
        self.sim: Any = None  #: the in-process TargetSim (virtual bus only)
        self.target_proc: Any = None  #: target_sim as a process of its own (other buses)
        self._target_bus: Any = None
        self.executor: Any = None  # the caller's nodes (add_node), spun by spin()/spin_once()
        self._executors: dict[str, Any] = {}
        self._shared: set[str] = set()  #: nodes on the shared executor (spin/spin_once)
        self._threads: list[threading.Thread] = []
        self._stop = threading.Event()
        self._stop_spinners = threading.Event()

    # ------------------------------------------------------------------ life cycle
    def start(self) -> None:
        import can
        import rclpy
        from rclpy.experimental import EventsExecutor
        from rclpy.parameter import Parameter

        # 50 µs, not run_node's 200 µs: here one interpreter holds every node, so a deadline
        # thread competes for the GIL with many more threads (measured in the demo: 200 µs let
        # the feedback age reach tens of ms and the loop go unstable; 50 µs did not).
        sys.setswitchinterval(SWITCH_INTERVAL)
        from hexa_runtime.dds import use_loopback

        use_loopback()  # DDS on this machine only (and the target's), unless HEXA_DDS=network
        if not rclpy.ok():
            # Our own SIGINT/SIGTERM handling (request_stop): rclpy's handler would invalidate
            # the context while the nodes' deadline threads still publish.
            rclpy.init(
                args=["all_in_one", "--ros-args", *self.ros_args] if self.ros_args else None,
                signal_handler_options=rclpy.signals.SignalHandlerOptions.NO,
            )
        self.executor = EventsExecutor()

        def overrides(name: str, extra: dict[str, Any] | None = None) -> list[Any]:
            values = {**(extra or {}), **self.params.get(name, {})}
            return [Parameter(k, value=v) for k, v in values.items()]

        bus_interface = self.interface
        if self.interface == "virtual":
            # The same in-process bus without python-can's per-frame deepcopy (fast_virtual.py).
            from hexa_hil_bridge.fast_virtual import INTERFACE, register

            register()
            bus_interface = INTERFACE
        if "target_sim" in self.names and self.interface != "virtual":
            self._start_target_process()
        elif "target_sim" in self.names:
            from hexa_hil_bridge.target_sim import REALTIME_PRIORITY, TargetConfig, TargetSim

            # preserve_timestamps on a virtual bus: each target frame carries the time of the
            # cycle it belongs to, as on the wire from a DSP that keeps its cycle (target_sim).
            self._target_bus = can.Bus(
                interface=bus_interface, channel=self.channel, preserve_timestamps=True
            )
            from hexa_hil_bridge.target_config import default_config_path

            config = TargetConfig.from_yaml(default_config_path())  # what target_sim runs
            if self.payload is not None:
                cx, cy, cz = (float(c) for c in self.payload[1])
                mech = dataclasses.replace(
                    config.mechanism, payload_mass=float(self.payload[0]),
                    payload_com=(cx, cy, cz), payload_inertia=(0.0,) * 6,
                )  # fmt: skip
                config = dataclasses.replace(config, mechanism=mech)
            if self.target_command_timeout is not None:
                fw = dataclasses.replace(
                    config.firmware, command_timeout=self.target_command_timeout
                )
                config = dataclasses.replace(config, firmware=fw)
            self.sim = TargetSim(self._target_bus, config, impl="c")  # ctypes: GIL released
            self.sim.start(priority=REALTIME_PRIORITY)  # the simulated DSP keeps its cycle
        if "hil_bridge" in self.names:
            from hexa_hil_bridge.hil_bridge_node import HilBridgeNode, _autostart

            node = HilBridgeNode(
                host_cycle=self.use_host_cycle,
                parameter_overrides=overrides(
                    "hil_bridge", {"interface": bus_interface, "channel": self.channel}
                ),
            )
            self._add("hil_bridge", node)
            if not _autostart(node):
                raise SuiteError(f"hil_bridge could not open {self.interface} {self.channel!r}")
        if "controller" in self.names:
            from hexa_controller.controller_node import ControllerNode

            controller = ControllerNode(
                host_cycle=self.use_host_cycle,
                # setpoints from ik_service in the same cycle; without it, from the topic
                cycle_setpoints=self.use_host_cycle and "ik_service" in self.names,
                parameter_overrides=overrides("controller"),
            )
            self._add("controller", controller)
        if "ik_service" in self.names:
            from hexa_kinematics.ik_service_node import IkServiceNode

            # Planning in a worker process: here it would share the GIL with every deadline
            # thread of the suite (planner_pool.py).
            ik_extra: dict[str, Any] = {"plan_in_subprocess": True}
            if self.use_host_cycle:
                # FK for /hexa/platform_pose at 50 Hz, not at every drive state: on the host
                # cycle it runs in the 500 Hz thread (a --ros-args value does not override this;
                # Suite(params=...) does).
                ik_extra["platform_pose_rate"] = 50.0
            ik_params = overrides("ik_service", ik_extra)
            self._add(
                "ik_service",
                IkServiceNode(host_cycle=self.use_host_cycle, parameter_overrides=ik_params),
            )
        if "recorder" in self.names:
            from hexa_recording.recorder_node import RecorderNode

            recorder = RecorderNode(parameter_overrides=overrides("recorder"))
            self.nodes["recorder"] = recorder
            # The recorder takes its messages itself (with their send times), on its own thread.
            self._start_spinner("recorder", recorder.spin, self._spinners_stopped)
        if self.use_host_cycle:
            from hexa_runtime.host_cycle import HostCycle, HostCycleError

            try:
                self.host_cycle = HostCycle(
                    self.nodes["hil_bridge"], self.nodes["controller"], self.nodes.get("ik_service")
                )
            except HostCycleError as exc:
                raise SuiteError(str(exc)) from exc
            self.host_cycle.start()
        self._check_target_process()  # it had the nodes' start-up to fail (e.g. a bad config)
        self._settle_process()

    def _start_target_process(self) -> None:
        """target_sim (the C firmware) as a process of its own on the bus, as a real board is
        its own computer; stopped by :meth:`stop`."""
        from hexa_hil_bridge.target_process import TargetProcess, TargetProcessError

        try:
            self.target_proc = TargetProcess(
                self.interface,
                self.channel,
                command_timeout=self.target_command_timeout,
                extra_args=self.target_args,
            )
        except TargetProcessError as exc:
            raise SuiteError(str(exc)) from exc

    def _check_target_process(self, timeout: float = 5.0) -> None:
        """Wait until the bridge hears the target process (at most ``timeout``); SuiteError if
        the process exits first (e.g. a bad configuration)."""
        import time

        from hexa_hil_bridge.target_process import TargetProcessError

        target = self.target_proc
        if target is None:
            return
        bridge = self.nodes.get("hil_bridge")
        end = time.monotonic() + timeout
        while target.running and time.monotonic() < end:
            core = getattr(bridge, "core", None)
            if core is None or core.stats.rx_frames > 0:
                return
            time.sleep(0.02)
        try:
            target.check()
        except TargetProcessError as exc:
            raise SuiteError(str(exc)) from exc

    def _stop_target_process(self) -> None:
        target, self.target_proc = self.target_proc, None
        if target is not None:
            target.stop()

    @staticmethod
    def _settle_process() -> None:
        """After start-up: :func:`~hexa_runtime.gc_policy.quiet_gc` (no full collections,
        survivors frozen every second). A full collection holds the GIL throughout: 8 ms over
        the start-up objects, and 16-70 ms in the demo once the run's data had built up, which
        stalled every deadline thread of the process."""
        from hexa_runtime.gc_policy import quiet_gc

        quiet_gc()

    def _add(self, name: str, node: Any) -> None:
        self.nodes[name] = node
        if not self.executor_per_node:
            self.executor.add_node(node)
            self._shared.add(name)
            return
        from rclpy.experimental import EventsExecutor

        executor = EventsExecutor()
        executor.add_node(node)
        self._executors[name] = executor
        self._start_spinner(name, self._spin_thread, executor)

    def _start_spinner(self, name: str, target: Any, *args: Any) -> None:
        thread = threading.Thread(target=target, args=args, name=f"spin_{name}", daemon=True)
        self._threads.append(thread)
        thread.start()

    def _spinners_stopped(self) -> bool:
        import rclpy

        return self._stop_spinners.is_set() or not rclpy.ok()

    def _spin_thread(self, executor: Any) -> None:
        while not self._spinners_stopped():
            executor.spin_once(timeout_sec=0.05)

    def add_node(self, node: Any) -> None:
        """An extra node of the caller's (e.g. the demo's driver), spun by spin()/spin_once()."""
        self.nodes[node.get_name()] = node
        self.executor.add_node(node)
        self._shared.add(node.get_name())

    def spin_once(self, timeout: float = 0.1) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def spin(self) -> None:
        import rclpy
        from rclpy.executors import ExternalShutdownException

        try:
            while rclpy.ok() and not self._stop.is_set():
                self.executor.spin_once(timeout_sec=0.1)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass

    def request_stop(self) -> None:
        self._stop.set()

    def stop(self) -> None:
        import rclpy

        if self.host_cycle is not None:
            self.host_cycle.stop()  # first: no cycle may run into nodes being torn down
            self.host_cycle = None
            # Then at once the bridge's DISABLE: nothing heartbeats any more, and tearing the
            # other nodes down (a planner worker, the recorder's file) can outlast the
            # target's heartbeat timeout (0.15 s).
            self.nodes["hil_bridge"]._stop_cycle()
        self._stop_spinners.set()
        for thread in self._threads:
            thread.join(timeout=2.0)
        for executor in self._executors.values():
            executor.shutdown()
        for name in reversed(list(self.nodes)):
            node = self.nodes[name]
            try:
                if name == "hil_bridge":
                    node._teardown()
                elif name == "recorder":
                    node.close()
                elif hasattr(node, "shutdown"):
                    node.shutdown()
            finally:
                if name in self._shared:
                    self.executor.remove_node(node)
                node.destroy_node()
        self.nodes.clear()
        if self.sim is not None:
            self.sim.stop()
        self._stop_target_process()
        if self._target_bus is not None:
            self._target_bus.shutdown()
        if self.executor is not None:
            self.executor.shutdown()
        rclpy.try_shutdown()


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args: list[str] = []
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        argv, ros_args = argv[:i], argv[i + 1 :]
    ap = argparse.ArgumentParser(prog="all_in_one", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--nodes", default=",".join(DEFAULT_NODES), help=f"any of {', '.join(NODE_NAMES)}"
    )
    ap.add_argument(
        "--interface",
        default="hexa_ipc",
        help="python-can interface: hexa_ipc (default; target_sim then runs as a process of its "
        "own), socketcan (the same on --channel), virtual (target_sim in this process)",
    )
    ap.add_argument("--channel", default="hexa", help="CAN channel (socketcan: vcan0, can0)")
    ap.add_argument("--record-path", help="also run the recorder, writing into this directory")
    ap.add_argument(
        "--separate-loops",
        action="store_true",
        help="each node runs its own deadline threads and they talk over DDS only (default: one "
        "host cycle drives hil_bridge, controller and ik_service when they run here)",
    )
    a = ap.parse_args(argv)
    try:
        nodes = parse_nodes(a.nodes)
        params: dict[str, dict[str, Any]] = {}
        if a.record_path:
            nodes = tuple(dict.fromkeys((*nodes, "recorder")))
            params["recorder"] = {"path": a.record_path}
        suite = Suite(
            nodes,
            interface=a.interface,
            channel=a.channel,
            params=params,
            ros_args=ros_args,
            host_cycle=not a.separate_loops,
        )
    except SuiteError as exc:
        print(f"all_in_one: {exc}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: suite.request_stop())
    signal.signal(signal.SIGINT, lambda *_: suite.request_stop())
    try:
        suite.start()
        print(
            f"all_in_one: running {', '.join(suite.names)} on {a.interface} {a.channel}", flush=True
        )
        suite.spin()
    except (SuiteError, ValueError, OSError) as exc:
        print(f"all_in_one: {exc}", file=sys.stderr)
        return 2
    finally:
        suite.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
