"""TargetSim on a python-can virtual bus: lockstep closed loop, real time, console script."""

import dataclasses
import itertools
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

from hexa_hil_bridge import protocol as p
from hexa_hil_bridge.firmware import FirmwareConfig
from hexa_hil_bridge.target_sim import TargetConfig, TargetConfigError, TargetSim, main

PKG_DIR = Path(__file__).resolve().parents[1]
_channels = itertools.count()


def channel() -> str:
    return f"hexa_target_sim_test_{os.getpid()}_{next(_channels)}"


class TinyHost:
    """A test host on the bus: heartbeat every 10 cycles, a PD per axis on the decoded feedback."""

    def __init__(self, bus: can.BusABC, kp: float, kd: float, torque_limit: float = 10.0) -> None:
        self.bus, self.kp, self.kd, self.limit = bus, kp, kd, torque_limit
        self.hb_counter = 0
        self.cmd_counter = [0, 0]
        self.feedback: dict[int, p.Feedback] = {}
        self.unwrap = [p.PositionUnwrapper() for _ in range(6)]
        self.q = [math.nan] * 6
        self.status: p.Status | None = None
        self.cycle = 0
        self.target: list[float] | None = None
        self.feedback_frames = [0] * 6

    def send(self, msg) -> None:
        i, d = p.encode(msg)
        self.bus.send(can.Message(arbitration_id=i, data=d, is_extended_id=False))

    def receive(self) -> None:
        while (m := self.bus.recv(0.0)) is not None:
            msg = p.decode(m.arbitration_id, bytes(m.data))
            if isinstance(msg, p.Feedback):
                self.feedback[msg.axis] = msg
                self.q[msg.axis] = p.counts_to_rad(
                    self.unwrap[msg.axis].update(msg.position_counts)
                )
                self.feedback_frames[msg.axis] += 1
            elif isinstance(msg, p.Status):
                self.status = msg

    def cycle_once(self) -> None:
        """One host cycle: read, heartbeat, PD, send commands."""
        self.receive()
        if self.cycle % 10 == 0:
            st = self.status
            mode = p.Mode.ENABLE
            if st is not None and st.faults:
                mode = p.Mode.FAULT_RESET
            self.hb_counter = p.next_counter(self.hb_counter)
            self.send(p.Heartbeat(self.hb_counter, mode))
        torque = [0.0] * 6
        if len(self.feedback) == 6 and self.target is not None:
            for k in range(6):
                e = self.target[k] - self.q[k]
                u = self.kp * e - self.kd * self.feedback[k].velocity
                torque[k] = max(-self.limit, min(self.limit, u))
        for g in (0, 1):
            self.cmd_counter[g] = p.next_counter(self.cmd_counter[g])
            self.send(p.Command(g, self.cmd_counter[g], tuple(torque[3 * g : 3 * g + 3])))
        self.cycle += 1


@pytest.fixture
def buses():
    ch = channel()
    target_bus = can.Bus(interface="virtual", channel=ch)
    host_bus = can.Bus(interface="virtual", channel=ch)
    yield target_bus, host_bus
    target_bus.shutdown()
    host_bus.shutdown()


def _gains(sim: TargetSim, wn: float = 80.0, zeta: float = 0.8) -> tuple[float, float]:
    J = sim.config.plant.inertia
    return J * wn * wn, 2 * zeta * wn * J


def _closed_loop(sim: TargetSim, host: TinyHost, cycles: int, trace=None) -> None:
    for _ in range(cycles):
        sim.step()
        host.cycle_once()
        if trace is not None:
            trace.append(list(sim.plant.q))


def test_lockstep_host_holds_each_axis(buses):
    target_bus, host_bus = buses
    sim = TargetSim(target_bus)
    host = TinyHost(host_bus, *_gains(sim))
    _closed_loop(sim, host, 100)  # boot (0.1 s), acknowledge REBOOTED, enable
    assert sim.firmware.state == p.State.ENABLED
    home = list(sim.plant.q)
    offsets = [math.radians(d) for d in (2.0, -3.0, 1.0, -1.5, 4.0, -0.5)]
    host.target = [h + o for h, o in zip(home, offsets, strict=True)]
    trace: list[list[float]] = []
    _closed_loop(sim, host, 1500, trace)  # 3 s
    settled = trace[250:]  # after 0.5 s
    worst = max(abs(q[k] - host.target[k]) for q in settled for k in range(6))
    bound = math.radians(0.05)  # stated bound: 0.05 deg (dry friction / Kp ~ 0.016 deg)
    print(f"hold error after settling: max {math.degrees(worst):.4f} deg (bound 0.05 deg)")
    assert worst < bound
    assert sum(sim.firmware.rejections.values()) == 0
    assert sim.firmware.state == p.State.ENABLED
    assert host.status is not None and host.status.state == p.State.ENABLED


def test_lockstep_5_degree_step_through_the_bus(buses):
    target_bus, host_bus = buses
    sim = TargetSim(target_bus)
    host = TinyHost(host_bus, *_gains(sim))
    _closed_loop(sim, host, 100)
    start = list(sim.plant.q)
    host.target = [q + math.radians(5.0) for q in start]
    trace: list[list[float]] = []
    _closed_loop(sim, host, 200, trace)
    band = 0.02 * math.radians(5.0)
    outside = [n for n, q in enumerate(trace) if abs(q[0] - host.target[0]) > band]
    settle = (outside[-1] + 1) / 500.0
    print(f"5 deg step via CAN (PD wn 80, zeta 0.8): 2 % settling {settle * 1e3:.0f} ms")
    assert settle <= 0.100


def test_lockstep_is_deterministic():
    runs = []
    for _ in range(2):
        ch = channel()
        with (
            can.Bus(interface="virtual", channel=ch) as tb,
            can.Bus(interface="virtual", channel=ch) as hb,
        ):
            cfg = TargetConfig.from_mapping({"faults": {"tx_drop": 0.1, "seed": 7}})
            sim = TargetSim(tb, cfg)
            host = TinyHost(hb, *_gains(sim))
            _closed_loop(sim, host, 120)
            host.target = [q + 0.05 for q in sim.plant.q]
            _closed_loop(sim, host, 200)
            runs.append((list(sim.plant.q), sim.frames_sent, sim.firmware.tx_dropped))
    assert runs[0] == runs[1]


def test_set_faults_and_reboot_at_run_time(buses):
    target_bus, host_bus = buses
    sim = TargetSim(target_bus)
    host = TinyHost(host_bus, *_gains(sim))
    _closed_loop(sim, host, 100)
    sim.set_faults(silent=True)
    before = sum(host.feedback_frames)
    _closed_loop(sim, host, 20)
    assert sum(host.feedback_frames) == before
    sim.set_faults(silent=False)
    sim.reboot()
    _closed_loop(sim, host, 100)
    assert sim.firmware.boot_count == 2
    assert host.status is not None and host.status.boot_count == 2
    with pytest.raises(ValueError):
        sim.set_faults(rx_drop=2.0)


def test_real_time_mode_one_second_at_500_hz(buses):
    target_bus, host_bus = buses
    sim = TargetSim(target_bus)
    host = TinyHost(host_bus, 0.0, 0.0)
    sim.start()
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < 1.0:
            host.receive()
            time.sleep(0.005)
    finally:
        sim.stop()
    host.receive()
    elapsed = time.monotonic() - t0
    print(
        f"real time: {sim.stats.cycles} cycles in {elapsed:.3f} s, feedback frames per axis "
        f"{host.feedback_frames}; {sim.stats.summary()}"
    )
    assert not sim.running and sim.error is None
    for n in host.feedback_frames:
        assert 475 <= n <= 515  # ~500 per axis in 1 s
    assert sim.stats.cycles == sum(host.feedback_frames) // 6


def test_config_file_matches_the_built_in_defaults():
    """All but one value: the file turns the mechanism on (the code's default, for the Python
    oracle, is off)."""
    cfg = TargetConfig.from_yaml(PKG_DIR / "config" / "target_sim.yaml")
    assert cfg.mechanism.enabled and not TargetConfig().mechanism.enabled
    assert dataclasses.replace(cfg, mechanism=TargetConfig().mechanism) == TargetConfig()


def test_config_errors_name_the_problem(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("plant:\n  gear_ratio: -1\n")
    with pytest.raises(TargetConfigError, match="gear_ratio"):
        TargetConfig.from_yaml(bad)
    bad.write_text("rate: 500\n")
    with pytest.raises(TargetConfigError, match="unknown keys"):
        TargetConfig.from_yaml(bad)
    with pytest.raises(TargetConfigError, match="initial_positions_deg"):
        TargetConfig.from_mapping({"initial_positions_deg": [0, 1, 2]})


def test_main_runs_for_a_duration_and_prints_a_summary(capsys):
    rc = main(
        ["--interface", "virtual", "--channel", channel(), "--duration", "0.3", "--rate", "200"]
    )
    out = capsys.readouterr().out
    assert rc == 0
    assert out.count("\n") == 1 and "frames sent" in out and "rejected 0" in out


@pytest.mark.parametrize(
    ("args", "named"),
    [(["--rx-drop", "3"], "rx_drop"), (["--realtime-priority", "150"], "--realtime-priority")],
)
def test_main_reports_configuration_errors(capsys, args, named):
    rc = main(["--interface", "virtual", "--channel", channel(), *args])
    err = capsys.readouterr().err
    assert rc == 2 and named in err, err


def test_console_script_stops_cleanly_on_sigterm():
    env = dict(os.environ)
    proc = subprocess.Popen(
        [sys.executable, "-m", "hexa_hil_bridge.target_sim", "--interface", "virtual",
         "--channel", channel(), "--encoder-noise", "1:5"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    try:
        time.sleep(1.5)
        assert proc.poll() is None
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert "target_sim:" in out and "frames sent" in out


@pytest.mark.parametrize("priority", [0, 60])
def test_real_time_thread_scheduling_is_asked_for_and_reported(buses, priority):
    """start(priority) asks for SCHED_FIFO in the thread itself; where it is refused (no
    CAP_SYS_NICE), the note says so and the target still runs."""
    target_bus, _ = buses
    sim = TargetSim(target_bus)
    assert sim.scheduling == "not started"
    sim.start(priority=priority)
    try:
        end = time.monotonic() + 2.0
        while sim.stats.cycles < 5 and time.monotonic() < end:
            time.sleep(0.01)
        policy = os.sched_getscheduler(sim._thread.native_id)  # type: ignore[union-attr]
    finally:
        sim.stop()
    assert sim.stats.cycles >= 5 and sim.error is None
    if priority == 0:
        assert sim.scheduling == "normal" and policy == os.SCHED_OTHER
    elif sim.scheduling == f"SCHED_FIFO {priority}":
        assert policy == os.SCHED_FIFO
    else:  # refused here (or turned off by HEXA_CONTROLLER_REALTIME=0): said, normal scheduling
        assert sim.scheduling.startswith("normal scheduling: SCHED_FIFO"), sim.scheduling
        assert policy == os.SCHED_OTHER


def test_a_bad_priority_is_refused_before_any_thread_starts(buses):
    sim = TargetSim(buses[0])
    with pytest.raises(ValueError, match=r"priority must be an integer in 0\.\.99"):
        sim.start(priority=100)
    assert not sim.running and sim.scheduling == "not started"


def _drain(bus: can.BusABC) -> list[can.Message]:
    out = []
    while (m := bus.recv(0.0)) is not None:
        out.append(m)
    return out


def test_a_cycle_takes_only_the_frames_stamped_by_its_time_and_stamps_its_own():
    ch = channel()
    target_bus = can.Bus(interface="virtual", channel=ch, preserve_timestamps=True)
    host_bus = can.Bus(interface="virtual", channel=ch)
    try:
        sim = TargetSim(target_bus)
        host_bus.send(can.Message(arbitration_id=0x080, data=bytes(8), is_extended_id=False))
        sent_at = time.time()
        sim.step(cycle_time=sent_at - 1.0)  # a cycle before the frame was sent
        assert sim.frames_received == 0  # it waits for its cycle
        out = _drain(host_bus)
        assert out and all(m.timestamp == sent_at - 1.0 for m in out)  # the cycle's time
        sim.step(cycle_time=sent_at + 0.002)
        assert sim.frames_received == 1
        host_bus.send(can.Message(arbitration_id=0x080, data=bytes(8), is_extended_id=False))
        sim.step(cycle_time=sent_at)  # stamped after this cycle: waits
        assert sim.frames_received == 1
        sim.step()  # lockstep (no time): every frame received so far
        assert sim.frames_received == 2
    finally:
        target_bus.shutdown()
        host_bus.shutdown()


@pytest.mark.parametrize("catch_up", [25, 0])
def test_after_waking_late_the_loop_catches_up_instead_of_skipping(buses, catch_up):
    """A 30 ms stall (the step's lock held, as a GIL holder would): with catch_up_cycles 25 the
    missed cycles run back to back, so the cycle count stays on the wall clock; with 0 they are
    skipped (the old behaviour) and simulated time lags."""
    target_bus, _ = buses
    fw = FirmwareConfig(command_timeout=0.1)  # catching up is also bounded by half of it: 25
    sim = TargetSim(target_bus, TargetConfig(firmware=fw), catch_up_cycles=catch_up)
    assert sim.catch_up_limit == catch_up
    sim.start()
    try:
        time.sleep(0.1)
        with sim._lock:  # the thread cannot step for 30 ms (15 cycles)
            time.sleep(0.03)
        time.sleep(0.1)
        t_end = time.monotonic()
    finally:
        sim.stop()
    elapsed_cycles = (t_end - sim._t0) / sim.period  # type: ignore[attr-defined]
    if catch_up:
        assert sim.stats.missed == 0 and sim.stats.caught_up >= 10, sim.stats.summary()
        assert sim.stats.cycles >= elapsed_cycles - 3, (sim.stats.cycles, elapsed_cycles)
    else:
        assert sim.stats.missed >= 10 and sim.stats.caught_up == 0, sim.stats.summary()
        assert sim.stats.cycles <= elapsed_cycles - 10


def test_after_skipping_the_next_cycle_has_the_time_it_runs_at():
    """With catching up off, a 30 ms stall skips the missed deadlines; the cycle run then is
    stamped with its own deadline near the wall clock, not the first deadline it missed (which
    would also hold back every host frame sent during the stall). Compared: each frame's stamp
    (its cycle's time) with the wall clock when it is sent."""
    bus = can.Bus(interface="virtual", channel=channel(), preserve_timestamps=True)
    lags: dict[float, float] = {}  # cycle time -> longest wait from it until a frame went out
    send = bus.send

    def timed_send(msg: can.Message, timeout: float | None = None) -> None:
        lags[msg.timestamp] = max(lags.get(msg.timestamp, 0.0), time.time() - msg.timestamp)
        send(msg, timeout)

    bus.send = timed_send  # type: ignore[method-assign]
    try:
        sim = TargetSim(bus, catch_up_cycles=0)
        sim.start()
        try:
            time.sleep(0.1)
            with sim._lock:  # the step waiting here had its time: the next deadlines are missed
                time.sleep(0.03)
            time.sleep(0.05)
        finally:
            sim.stop()
        assert sim.stats.missed >= 10 and len(lags) > 50, (sim.stats.summary(), len(lags))
        # The stalled step itself goes out late; the one after it must not. (A late wake-up of
        # the machine makes one late cycle too, never two in a row: the next one skips ahead.)
        late = sorted(t for t, x in lags.items() if x > 0.01)
        assert late, "the stalled step should have gone out > 10 ms after its time"
        pairs = [(a, b) for a, b in itertools.pairwise(late) if b - a < 1.5 * sim.period]
        assert not pairs, f"consecutive cycles sent > 10 ms after their time: {pairs}"
    finally:
        bus.shutdown()


def test_catching_up_never_spans_half_a_watchdog():
    """With the real firmware's 20 ms command timeout at 500 Hz: at most 5 cycles (10 ms), so a
    stall of the whole machine (no host frames either) does not become COMMAND_TIMEOUT."""
    bus = can.Bus(interface="virtual", channel=channel())
    try:
        assert TargetSim(bus).catch_up_limit == 5
        assert TargetSim(bus, catch_up_cycles=2).catch_up_limit == 2
    finally:
        bus.shutdown()


def test_catch_up_cycles_is_checked():
    with pytest.raises(TargetConfigError, match="catch_up_cycles"):
        TargetSim(can.Bus(interface="virtual", channel=channel()), catch_up_cycles=-1)


def test_a_frame_stamped_by_another_clock_is_never_held_back():
    """Host frames stamped ahead of this machine's wall clock (a clock step, an adapter's own
    clock) are taken at once and counted, not deferred until their time comes."""
    ch = channel()
    target_bus = can.Bus(interface="virtual", channel=ch)
    host_bus = can.Bus(interface="virtual", channel=ch, preserve_timestamps=True)
    try:
        sim = TargetSim(target_bus)
        for _ in range(3):
            host_bus.send(
                can.Message(
                    timestamp=time.time() + 5.0, arbitration_id=0x080, data=bytes(8),
                    is_extended_id=False,
                )
            )  # fmt: skip
        sim.step(cycle_time=time.time())
        assert sim.frames_received == 3 and sim.future_stamped == 3
    finally:
        target_bus.shutdown()
        host_bus.shutdown()


@pytest.mark.parametrize("impl", ["c", "python"])
def test_main_runs_the_c_target_on_hexa_ipc_and_the_python_one_on_request(
    tmp_path, monkeypatch, capfd, impl
):
    """target_sim on hexa_ipc runs the C executable by default (as a child when called as a
    function); --impl python the Python oracle. Both write the same stats file."""
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    stats = tmp_path / "stats.json"
    rc = main(
        ["--impl", impl, "--interface", "hexa_ipc", "--channel", "cli", "--duration", "0.5",
         "--stats-file", str(stats), "--rate", "250"]
    )  # fmt: skip
    out = capfd.readouterr().out
    assert rc == 0, out
    assert out.startswith("hexa_target:" if impl == "c" else "target_sim:"), out
    assert "(0.5" in out or "simulated at 250 Hz" in out, out
    s = json.loads(stats.read_text())
    assert 100 <= s["cycles"] <= 130 and s["state"] == "IDLE" and s["frames_sent"] > 0, s
    assert s["bus_dropped"] == 0


def test_the_c_firmware_in_target_sim_sends_what_the_python_one_sends() -> None:
    """TargetSim(impl="c") (ctypes) against the oracle: the same host, the same frames out,
    every cycle, through enabling and a move."""
    runs = []
    for impl in ("c", "python"):
        ch = channel()
        target_bus = can.Bus(interface="virtual", channel=ch)
        host_bus = can.Bus(interface="virtual", channel=ch)
        spy = can.Bus(interface="virtual", channel=ch)
        try:
            sim = TargetSim(target_bus, TargetConfig(), impl=impl)
            host = TinyHost(host_bus, kp=40.0, kd=1.5)
            frames = []
            for k in range(600):
                if k == 300:
                    host.target = [q + 0.05 for q in sim.plant.q]
                sim.step()
                host.cycle_once()
                while (m := spy.recv(0.0)) is not None:
                    if m.arbitration_id in p.TARGET_IDS:
                        frames.append((m.arbitration_id, bytes(m.data)))
            runs.append((frames, list(sim.plant.q), sim.firmware.state))
        finally:
            for bus in (target_bus, host_bus, spy):
                bus.shutdown()
    (c_frames, c_q, c_state), (py_frames, py_q, py_state) = runs
    assert c_state == py_state == p.State.ENABLED
    assert len(c_frames) > 3000 and c_frames == py_frames
    assert c_q == py_q


def test_an_unknown_impl_is_refused() -> None:
    bus = can.Bus(interface="virtual", channel=channel())
    try:
        with pytest.raises(TargetConfigError, match="impl must be one of"):
            TargetSim(bus, TargetConfig(), impl="fortran")
    finally:
        bus.shutdown()
