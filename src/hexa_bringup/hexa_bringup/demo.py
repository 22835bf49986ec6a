"""``demo``: the full HIL loop on the simulated target, in real time, with a scenario.

``make demo`` runs it. Four processes, as a real rig is built: the control process (the
all-in-one :class:`~hexa_bringup.all_in_one.Suite`: ik_service, controller, hil_bridge on one
host cycle, plus the demo's driver node), target_sim (the C firmware, SCHED_FIFO 60 where
permitted), ``can_tap`` (writes the CAN bag) and the topic recorder, on a ``hexa_ipc`` bus. The
driver does what a user's node would do over DDS: enables the controller
(``/hexa/controller/enable``), publishes the scenario's goals (:mod:`hexa_bringup.scenario`:
home, a 2 cm circle with tilt, a tilt sweep, a 360° yaw turn, an unreachable goal that must be
rejected, home) and listens to ``/hexa/goal_status`` and ``/diagnostics``; then two MoveToPose
goals through the action client (5 mm up, home), whose feedback and results it prints. The
tracking figures
come from the recorded bag afterwards (setpoints and drive states with their stamps); how each
process kept its cycle from the host cycle's counters, the target's ``--stats-file`` and
``/proc`` (:func:`keeping_up`).

Options (also as environment variables, which ``make demo`` passes on):
``--interface``/``CAN_INTERFACE`` (``hexa_ipc``: :mod:`hexa_hil_bridge.ipc_bus`, no vcan or root,
channel ``hexa_demo_<pid>``; ``socketcan``: the same processes on ``--channel``/``CAN_CHANNEL``,
default ``vcan0``; ``virtual``: the target (the C firmware through ctypes) in the control
process and the bridge recording the CAN bag, for comparison) and ``--target``/``TARGET``
(``sim``; ``none`` = a real board on the bus, no target_sim).

Output in ``--out`` (``out/``): ``demo_summary.json`` (every number of the printed summary),
``demo_drives.png`` (commanded vs measured per drive, tracking error), ``demo_pose_error.png``
(platform pose error over time), ``demo_loop_period.png`` (loop period histograms),
``demo_target_stats.json`` and the bag directory ``demo_bag/`` (``demo_topics_0.mcap`` from the
recorder, ``demo_can_0.mcap`` from the tap, or the bridge with ``virtual``). Tracking error =
commanded drive position (the setpoint stream, interpolated at the feedback's timestamp) minus
measured position; pose error = FK of the commanded drives vs FK of the measured ones.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .all_in_one import Suite, SuiteError
from .demo_analysis import bag_counts, plot_run, steady_torques, track
from .demo_driver import make_driver
from .demo_report import (
    ProcessCpu,
    host_cycle_stats,
    keeping_up,
    loop_periods,
    print_summary,
    target_stats,
)
from .lockstep import DEMO_IK_OVERRIDES, DEMO_PAYLOAD, REQUESTS_TOPIC
from .scenario import Step, demo_scenario

__all__ = [
    "DEMO_IK_OVERRIDES", "DEMO_PAYLOAD", "DEMO_TOPICS", "Demo", "keeping_up", "main", "make_driver",
]  # fmt: skip

#: s: how long the script waits for an event (an answer, a subscriber, the first status of a
#: goal) before it gives up: a bound for a slow or loaded machine, not a measure of it (the
#: outcomes are checked when the events come; docs/testing.md)
WAIT_S = 30.0

DEMO_TOPICS = [
    "/hexa/goal_pose",
    "/hexa/goal_path",
    "/hexa/goal_trajectory",
    "/hexa/goal_status",
    "/hexa/drive_setpoints",
    "/hexa/drive_states",
    "/hexa/drive_commands",
    "/hexa/platform_pose",
    REQUESTS_TOPIC,
    "/diagnostics",
]


class Demo:
    def __init__(
        self,
        out: Path,
        interface: str,
        channel: str,
        target: str,
        host_cycle: bool = True,
        payload: tuple[float, tuple[float, float, float]] = DEMO_PAYLOAD,
    ) -> None:
        self.out = out
        #: (kg, centre of mass [m] in hexa_platform): on the simulated platform and in ik_service
        self.payload = payload
        self.host_cycle = host_cycle
        self.interface, self.channel, self.target = interface, channel, target
        self.steps = demo_scenario()
        self.bag_dir = out / "demo_bag"
        self.phases: list[dict[str, Any]] = []
        self.actions: list[dict[str, Any]] = []  #: the MoveToPose goals after the scenario
        self.rejected_reason: str | None = None
        self.errors: list[str] = []
        self.recorder_proc: subprocess.Popen[str] | None = None
        self.tap_proc: subprocess.Popen[str] | None = None
        self.tap_in_process = True
        self.backlog_at_enable = 0  #: frames dropped from read backlogs before the scenario
        self.target_stats_file = out / "demo_target_stats.json"
        self.cpu = ProcessCpu()

    def _spawn(self, name: str, args: list[str]) -> subprocess.Popen[str]:
        # A session of its own: a Ctrl-C reaches the demo only, which stops each in its turn.
        proc = subprocess.Popen(
            [sys.executable, "-m", *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, start_new_session=True,
        )  # fmt: skip
        self.cpu.add(name, proc.pid)
        return proc

    def run(self) -> dict[str, Any]:
        if self.bag_dir.exists():
            shutil.rmtree(self.bag_dir)
        self.bag_dir.mkdir(parents=True)
        self.target_stats_file.unlink(missing_ok=True)  # never report an older run's figures
        nodes = ["ik_service", "controller", "hil_bridge"]
        if self.target == "sim":
            nodes.append("target_sim")  # the C target: its own process, or ctypes (virtual)
        # On a bus that reaches other processes, the CAN bag is written by a passive tap of its
        # own (another listener on the bus), so the control process does no recording work; it
        # starts first and stops last, so it has every frame of the run.
        self.tap_in_process = self.interface == "virtual"
        suite = Suite(
            nodes,
            interface=self.interface,
            channel=self.channel,
            params=self._params(),
            # The firmware's command watchdog is 20 ms. With the target in this interpreter
            # (virtual) it is relaxed to 100 ms, as in the system tests; as its own process,
            # the C target keeps the firmware's 20 ms.
            target_command_timeout=0.1 if self.interface == "virtual" else None,
            target_args=["--stats-file", str(self.target_stats_file)],
            payload=self.payload if self.target == "sim" else None,
            host_cycle=self.host_cycle,
        )
        t_start = time.monotonic()
        driver = None
        try:
            # The topic recorder is a process of its own, as `ros2 bag record` would be: it
            # takes ~2,500 messages/s, which in the suite's interpreter would compete for its GIL.
            topics = "[" + ",".join(DEMO_TOPICS) + "]"
            self.recorder_proc = self._spawn(
                "recorder",
                ["hexa_recording.recorder_node", "--ros-args", "-p", f"path:={self.bag_dir}",
                 "-p", "stem:=demo_topics", "-p", f"topics:={topics}"],
            )  # fmt: skip
            if not self.tap_in_process:
                self.tap_proc = self._spawn(
                    "can_tap",
                    ["hexa_hil_bridge.can_tap", "--interface", self.interface, "--channel",
                     self.channel, "--path", str(self.bag_dir), "--stem", "demo_can"],
                )  # fmt: skip
                _wait_for_line(self.tap_proc, "can_tap: recording", "the CAN tap")
            suite.start()
            if suite.target_proc is not None:
                self.cpu.add("target_sim", suite.target_proc.pid)
            driver = make_driver(self.steps)
            suite.add_node(driver)
            worker = threading.Thread(target=self._script, args=(suite, driver), daemon=True)
            self.cpu.start()
            worker.start()
            while worker.is_alive():
                suite.spin_once(0.05)
            cpu = self.cpu.stop()
            wall = time.monotonic() - t_start
            ctrl = suite.nodes["controller"]
            ik = suite.nodes["ik_service"]
            bridge = suite.nodes["hil_bridge"]
            loop = {
                "controller": loop_periods(ctrl.periods, ctrl.config.rate_hz, ctrl.overruns),
                "ik_stream": loop_periods(ik.periods, ik.rate, ik.missed_ticks),
            }
            stats = vars(bridge.core.stats).copy() if bridge.core is not None else {}
            nonzero = int(ctrl.nonzero_while_disabled)
            keeping: dict[str, Any] = {  # how each process kept its cycle
                "host_cycle": host_cycle_stats(
                    suite.host_cycle, bridge.runner, self.backlog_at_enable
                ),
                "target_sim": target_stats(suite.sim),
                "cpu_percent": cpu,
            }
            target_in_process = suite.sim is not None
        finally:
            _stop_process(self.recorder_proc, "recorder")  # closes the bag (SIGINT)
            suite.stop()  # the host's DISABLE, then the target
            _stop_process(self.tap_proc, "can_tap")
        if target_in_process and "target_sim" in keeping:  # how it was left, after the stop
            fw = suite.sim.firmware
            keeping["target_sim"].update(state=fw.state.name, faults=int(fw.faults_word))
        if not target_in_process and self.target_stats_file.is_file():
            keeping["target_sim"] = {
                "process": True,
                "impl": "C firmware",
                **json.loads(self.target_stats_file.read_text()),
            }
        keeping["keeping_up"] = keeping_up(keeping)
        if self.tap_in_process:
            self._rename_can_bag()
        assert driver is not None
        return {**self._summary(driver, loop, stats, nonzero, wall), **keeping}

    def _params(self) -> dict[str, dict[str, Any]]:
        return {
            # FK for /hexa/platform_pose at 50 Hz, not at every drive state (500 Hz): in one
            # interpreter every callback is time the deadline threads wait for the GIL.
            "ik_service": {**DEMO_IK_OVERRIDES, "platform_pose_rate": 50.0},
            # Stale feedback: the node defaults (older than 20 ms for 15 cycles, 50 ms in all, as
            # the bridge's silent_cycles below): margin for a whole-VM pause of a shared 2-core
            # machine (tens of ms; docs/performance.md).
            "controller": {"diagnostics_period": 0.25},
            "hil_bridge": {
                "record": self.tap_in_process,
                "record_path": str(self.bag_dir),
                "diagnostics_period": 0.5,
                # Target silent: 25 cycles (50 ms; the node's default is 5 = 10 ms), so that a
                # 20-25 ms pause of the whole VM does not latch TARGET_SILENT and stop the demo.
                "silent_cycles": 25,
            },
        }

    # ------------------------------------------------------------------ the script
    def _script(self, suite: Suite, driver: Any) -> None:
        from std_srvs.srv import SetBool, Trigger

        t0 = time.monotonic()
        try:
            self._say(t0, "start", "waiting for drive feedback")
            _wait(lambda: driver.feedback > 10, WAIT_S, "drive feedback from the target")
            _wait(lambda: driver.enable_client.service_is_ready(), WAIT_S, "the controller")
            _wait(lambda: driver.reset_client.service_is_ready(), WAIT_S, "the controller")
            # The topic recorder (its own process) must hear the one-off messages: the
            # controller's request log (the enable) and the goals. Wait until it subscribes
            # (the goals also have ik_service as a subscriber).
            requests = suite.nodes["controller"].pub_requests
            if not _wait_soft(
                lambda: (
                    requests.get_subscription_count() >= 1
                    and all(
                        pub.get_subscription_count() >= 2
                        for pub in (driver.pub_pose, driver.pub_path, driver.pub_traj)
                    )
                ),
                WAIT_S,
            ):
                self.errors.append(f"the recorder did not subscribe within {WAIT_S:g} s")
            time.sleep(0.2)  # start-up settles (DDS discovery)
            for attempt in range(5):
                state = driver.diag.get("hexa/controller", {}).get("state", "")
                if state in ("FAULT", "ESTOP"):  # e.g. feedback stale while starting up
                    fut = driver.reset_client.call_async(Trigger.Request())
                    _wait(fut.done, WAIT_S, "the reset service")
                    time.sleep(0.3)
                fut = driver.enable_client.call_async(SetBool.Request(data=True))
                _wait(fut.done, WAIT_S, "the enable service")
                res = fut.result()
                for _ in range(20):
                    time.sleep(0.1)
                    state = driver.diag.get("hexa/controller", {}).get("state", "")
                    if state == "ENABLED":
                        break
                if res.success and state == "ENABLED":
                    break
                reason = driver.diag_message.get("hexa/controller", "")
                self._say(t0, "start", f"enable attempt {attempt + 1}: {res.message}; {reason}")
            else:
                raise RuntimeError("the controller did not reach ENABLED")
            bridge_ok = _wait_soft(
                lambda: driver.diag.get("hexa/hil_bridge", {}).get("target_state") == "ENABLED",
                3.0,
            )
            self._say(t0, "start", f"controller ENABLED, target {'ENABLED' if bridge_ok else '?'}")
            time.sleep(0.3)
            runner = suite.nodes["hil_bridge"].runner
            self.backlog_at_enable = runner.rx_backlog_dropped if runner is not None else 0
            driver.watch = True
            for step in self.steps:
                self._run_step(t0, driver, step)
            home = self.steps[0].poses[0]
            for dz in (0.005, 0.0):  # 5 mm up and back home, through the action
                self._run_action(t0, driver, home, dz)
            driver.watch = False
        except Exception as exc:  # noqa: BLE001 - reported in the summary, never hangs
            self.errors.append(f"{type(exc).__name__}: {exc}")
            print(f"demo: {exc}", file=sys.stderr, flush=True)

    def _run_step(self, t0: float, driver: Any, step: Step) -> None:
        start_index = len(driver.statuses)
        begin = time.monotonic()
        wall_begin = time.time()
        driver.publish_goal(step)
        first = driver.wait_status(start_index, {1, 5}, WAIT_S)  # ACTIVE or REJECTED
        phase: dict[str, Any] = {"phase": step.phase, "kind": step.kind}
        if first is None:
            raise RuntimeError(f"{step.phase}: no goal status within {WAIT_S:g} s")
        phase["goal_id"], phase["status_text"] = first[1], first[3]
        if step.expect == "reject":
            phase["result"] = "rejected" if first[2] == 5 else "ACCEPTED (wrong)"
            if first[2] == 5:
                self.rejected_reason = first[3]
            self._say(t0, step.phase, f"{phase['result']}: {first[3]}")
        else:
            if first[2] != 1:
                raise RuntimeError(f"{step.phase}: goal rejected: {first[3]}")
            self._say(t0, step.phase, first[3])
            while True:
                done = driver.wait_status(start_index, {3, 2, 4}, 1.0)
                fe = driver.diag.get("hexa/controller", {})
                worst = max(
                    (abs(float(v)) for k, v in fe.items() if k.startswith("following_error_")),
                    default=float("nan"),
                )
                if done is not None:
                    phase["result"] = {3: "reached", 2: "preempted", 4: "aborted"}[done[2]]
                    # ik_service's own words: the measured arrival error, or why it aborted
                    phase["end_text"] = done[3]
                    self._say(t0, step.phase, done[3])
                    break
                state = fe.get("state", "ENABLED")
                left = "" if state == "ENABLED" else f"; controller {state}: {fe.get('reason')}"
                self._say(t0, step.phase, f"moving, following error max {worst:.3f} mrad{left}")
                if time.monotonic() - begin > 120.0:
                    raise RuntimeError(f"{step.phase}: not reached within 120 s")
        time.sleep(step.settle)
        phase["t_start"] = begin - t0
        phase["t_end"] = time.monotonic() - t0
        phase["stamp_range"] = (wall_begin, time.time())
        self.phases.append(phase)

    def _run_action(self, t0: float, driver: Any, home: Any, dz: float) -> None:
        """One MoveToPose goal through the action client: its feedback printed twice a second,
        its result (the measured arrival error) in the summary."""
        from hexa_kinematics.goal_outcome import OutcomeCode
        from hexa_msgs_py.action import MoveToPose

        goal = MoveToPose.Goal()
        goal.target.header.frame_id = "hexa_base"
        p, q = goal.target.pose.position, goal.target.pose.orientation
        p.x, p.y, p.z = home.position[0], home.position[1], home.position[2] + dz
        q.x, q.y, q.z, q.w = home.orientation
        name = "action"
        _wait(lambda: driver.move.server_is_ready(), WAIT_S, "the /hexa/move_to_pose action")
        feedback: list[Any] = []
        begin, wall_begin = time.monotonic(), time.time()
        sent = driver.move.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m))
        _wait(sent.done, WAIT_S, "the action's goal response")
        done = sent.result().get_result_async()
        shown = 0.0
        while not done.done():
            if time.monotonic() - begin > 60.0:
                raise RuntimeError("action: no result within 60 s")
            if feedback and time.monotonic() - shown >= 0.5:
                f = feedback[-1].feedback
                self._say(t0, name, f"feedback: {f.progress * 100:3.0f} %, {f.time_left:.2f} s "
                          f"left, {f.position_error * 1e3:.3f} mm from the target, following "
                          f"error {f.max_following_error * 1e3:.3f} mrad")  # fmt: skip
                shown = time.monotonic()
            time.sleep(0.05)
        r = done.result().result
        code = OutcomeCode(r.code)
        self._say(t0, name, f"result {code.name}: {r.message}")
        self.actions.append(
            {
                "phase": name,
                "kind": "MoveToPose",
                "result": "reached" if code == OutcomeCode.REACHED else code.name.lower(),
                "status_text": f"MoveToPose z {dz * 1e3:+.0f} mm from home: {code.name}, "
                f"{len(feedback)} feedback messages",
                "end_text": r.message,
                "position_error_mm": round(r.position_error * 1e3, 5),
                "angle_error_deg": round(math.degrees(r.angle_error), 5),
                "t_start": begin - t0,
                "t_end": time.monotonic() - t0,
                "stamp_range": (wall_begin, time.time()),
            }
        )

    @staticmethod
    def _say(t0: float, phase: str, text: str) -> None:
        print(f"[{time.monotonic() - t0:6.1f} s] {phase:7} {text}", flush=True)

    def _rename_can_bag(self) -> None:
        for f in sorted(self.bag_dir.glob("*.mcap")):
            if not f.name.startswith("demo_topics"):
                f.rename(self.bag_dir / f"demo_can_{f.stem.rsplit('_', 1)[-1]}.mcap")

    # ------------------------------------------------------------------ analysis
    def _summary(
        self, driver: Any, loop: dict[str, Any], stats: dict[str, Any], nonzero: int, wall: float
    ) -> dict[str, Any]:
        summary: dict[str, Any] = {
            "wall_time_s": round(wall, 2),
            "errors": self.errors,
            "phases": self.phases,
            "actions": self.actions,
            "rejected_goal_reason": self.rejected_reason,
            "loop": loop,
            "can": {
                k: stats.get(k)
                for k in ("tx_frames", "rx_frames", "rx_feedback", "rx_malformed", "late_feedback")
            },
            "nonzero_commands_while_disabled": nonzero,
        }
        ranges = [p["stamp_range"] for p in self.phases if "stamp_range" in p]
        lo, hi = (ranges[0][0], ranges[-1][1]) if ranges else (0.0, 0.0)
        tr = track(self.bag_dir / "demo_topics_0.mcap", lo, hi) if ranges else None
        if tr is None:
            summary["ok"] = False
            return summary
        if tr.fk_failures:
            self.errors.append(f"FK of the measured drives failed for {tr.fk_failures} samples")
        summary["tracking"], summary["pose_error"] = tr.figures()
        summary["bag"] = bag_counts(self.bag_dir)
        summary["payload"] = {"mass_kg": self.payload[0], "com_m": list(self.payload[1])}
        back = [p for p in self.phases if p.get("phase") == "back" and "stamp_range" in p]
        if back:  # at rest at home after the last goal: its settle time
            hi = back[-1]["stamp_range"][1]
            summary["steady_torque"] = steady_torques(
                self.bag_dir / "demo_topics_0.mcap", hi - 0.4, hi, self.payload
            )
        summary["controller_left_enabled"] = list(driver.left_enabled)
        summary["scenario_completed"] = bool(
            self.rejected_reason is not None
            and all(p.get("result") in ("reached", "rejected") for p in self.phases)
            and len(self.phases) == len(self.steps)
            and len(self.actions) == 2
            and all(a.get("result") == "reached" for a in self.actions)
            and nonzero == 0
        )
        pe_s = summary["pose_error"]
        summary["within_bounds"] = {
            "tracking_rms_le_0.5_mrad": max(summary["tracking"]["rms_mrad"]) <= 0.5,
            "pose_position_rms_le_0.2_mm": pe_s["position_rms_mm"] <= 0.2,
            "pose_angle_rms_le_0.02_deg": pe_s["angle_rms_deg"] <= 0.02,
        }
        # OK: every goal did what it should AND the drives followed (the controller stayed
        # ENABLED). The bounds are reported, not part of OK.
        summary["ok"] = bool(
            summary["scenario_completed"] and not self.errors and not driver.left_enabled
        )
        plot_run(self.out, self.phases, tr.t - lo, tr.cmd, tr.q, tr.err,
                 (tr.t[tr.idx] - lo, tr.pos_err, tr.ang_err), loop, lo)  # fmt: skip
        return summary


def _stop_process(proc: subprocess.Popen[str] | None, name: str) -> None:
    """SIGINT (a clean close), then SIGKILL after 10 s; its output goes to ours on failure."""
    import signal

    if proc is None or proc.poll() is not None:
        return
    proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        print(f"demo: {name} did not stop on SIGINT; killed", file=sys.stderr)
    if proc.returncode not in (0, -2):
        print(f"demo: {name} exited with {proc.returncode}:\n{out[-2000:]}", file=sys.stderr)


def _wait_for_line(proc: subprocess.Popen[str], start: str, what: str) -> None:
    """Read ``proc``'s output until a line starts with ``start``; SuiteError if it ends first."""
    assert proc.stdout is not None
    seen: list[str] = []
    for line in proc.stdout:
        if line.startswith(start):
            return
        seen.append(line)
    proc.wait(timeout=10)
    raise SuiteError(f"{what} did not start (exit {proc.returncode}): {''.join(seen)}".strip())


def _wait(pred: Any, timeout: float, what: str) -> None:
    if not _wait_soft(pred, timeout):
        raise RuntimeError(f"timed out after {timeout} s waiting for {what}")


def _wait_soft(pred: Any, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.02)
    return bool(pred())


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="demo", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("out"))
    ap.add_argument(
        "--interface",
        default=os.environ.get("CAN_INTERFACE") or "hexa_ipc",
        help="hexa_ipc (default: the target in its own process, no root), socketcan, or virtual "
        "(the target in the control process)",
    )
    ap.add_argument("--channel", default=os.environ.get("CAN_CHANNEL") or "")
    ap.add_argument("--target", default=os.environ.get("TARGET") or "sim", choices=("sim", "none"))
    ap.add_argument(
        "--payload-kg", type=float, default=DEMO_PAYLOAD[0],
        help=f"payload on the simulated platform and in ik_service (default {DEMO_PAYLOAD[0]:g})",
    )  # fmt: skip
    ap.add_argument(
        "--payload-com", type=float, nargs=3, default=DEMO_PAYLOAD[1], metavar="M",
        help="its centre of mass in hexa_platform [m] (default 0 0 0.05)",
    )  # fmt: skip
    ap.add_argument(
        "--separate-loops",
        action="store_true",
        help="the nodes' own deadline threads, DDS between them (default: one host cycle)",
    )
    a = ap.parse_args(argv)
    # hexa_ipc: a channel of this run's own, so that two demos on one machine never share a bus
    default_channel = {"virtual": "hexa_demo", "hexa_ipc": f"hexa_demo_{os.getpid()}"}
    channel = a.channel or default_channel.get(a.interface, "vcan0")
    if a.interface == "virtual" and a.target == "none":
        print("demo: TARGET=none needs a real bus (CAN_INTERFACE=socketcan)", file=sys.stderr)
        return 2
    from hexa_runtime.dds import use_loopback

    use_loopback()  # DDS on this machine only, for the demo's processes too
    a.out.mkdir(parents=True, exist_ok=True)
    com = (float(a.payload_com[0]), float(a.payload_com[1]), float(a.payload_com[2]))
    demo = Demo(a.out, a.interface, channel, a.target, host_cycle=not a.separate_loops,
                payload=(float(a.payload_kg), com))  # fmt: skip
    print(
        f"demo: ik_service, controller, hil_bridge, recorder"
        f"{', target_sim' if a.target == 'sim' else ''} on {a.interface} {channel}; "
        f"payload {a.payload_kg:g} kg at {tuple(com)} m; "
        f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}",
        flush=True,
    )
    try:
        summary = demo.run()
    except SuiteError as exc:
        print(f"demo: {exc}", file=sys.stderr)
        return 2
    for d in summary["loop"].values():
        d.pop("samples_us", None)
    (a.out / "demo_summary.json").write_text(json.dumps(summary, indent=2))
    print_summary(summary)
    print(f"written: {a.out}/demo_summary.json, demo_drives.png, demo_pose_error.png, "
          f"demo_loop_period.png, {demo.bag_dir}/")  # fmt: skip
    return 0 if summary.get("ok") else 1


if __name__ == "__main__":
    raise SystemExit(main())
