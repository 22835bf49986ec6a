"""The C target (firmware_c/) against the Python firmware and plant (the oracle).

* differential: the same host frames into both, the same frames out byte for byte every cycle,
  plant positions/velocities within 1e-9 (a 10 s scenario; and 3 s with every fault knob on);
* the 100,000-frame fuzz of test_protocol.py: no crash, the same rejection counters;
* the build is warning-free (-Wall -Wextra -Wpedantic -Werror), a C driver under ASan/UBSan;
* the ``hexa_target`` executable over hexa_ipc: boots, takes reset/enable/commands, sends
  feedback, stops on SIGTERM with its summary line; its CPU use is printed.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os
import random
import shutil
import signal
import subprocess
import time
from pathlib import Path

import can
import pytest

from hexa_hil_bridge import c_build, c_target
from hexa_hil_bridge import protocol as p
from hexa_hil_bridge.c_target import CFirmware
from hexa_hil_bridge.firmware import FaultInjection, Firmware, FirmwareConfig
from hexa_hil_bridge.ipc_bus import INTERFACE as IPC
from hexa_hil_bridge.ipc_bus import register as register_ipc
from hexa_hil_bridge.plant import Plant, _discretise
from hexa_hil_bridge.target_sim import TargetConfig

S, M, F, A = p.State, p.Mode, p.Fault, p.AxisFlag
GCC = shutil.which("gcc")
pytestmark = pytest.mark.skipif(GCC is None, reason="gcc is not installed: C target not built")


@pytest.fixture(scope="module")
def paths() -> c_target.BuildPaths:
    return c_target.build()


def pair(config: TargetConfig | None = None, q0=None) -> tuple[Firmware, CFirmware]:
    """The Python firmware (oracle) and the C firmware from one TargetConfig."""
    cfg = config if config is not None else TargetConfig()
    q0 = list(q0) if q0 is not None else None
    plant = Plant(cfg.plant, 1.0 / cfg.rate_hz, q0)
    py = Firmware(plant, cfg.firmware, dataclasses.replace(cfg.faults))
    return py, CFirmware(cfg, initial_positions=q0 if q0 is not None else plant.q)


class Twin:
    """Feeds the same frames to both firmwares and checks they agree, frame by frame."""

    def __init__(self, py: Firmware, c: CFirmware) -> None:
        self.py, self.c = py, c
        self.counters = {p.ID_HEARTBEAT: 0, 0x100: 0, 0x101: 0}
        self.max_dq = self.max_dv = 0.0
        self.frames = 0
        self.results: dict[str | None, int] = {}

    def receive(self, arbitration_id: int, data: bytes, **kw: bool) -> str | None:
        a = self.py.receive(arbitration_id, data, **kw)
        b = self.c.receive(arbitration_id, data, **kw)
        assert a == b, (self.py.cycle, hex(arbitration_id), data.hex(), a, b)
        self.results[a] = self.results.get(a, 0) + 1
        return a

    def _next(self, i: int) -> int:
        self.counters[i] = p.next_counter(self.counters[i])
        return self.counters[i]

    def heartbeat(self, mode: M, version: int = p.PROTOCOL_VERSION) -> str | None:
        return self.receive(*p.encode(p.Heartbeat(self._next(p.ID_HEARTBEAT), mode, version)))

    def command(self, efforts) -> None:
        for g in (0, 1):
            e = tuple(efforts[3 * g : 3 * g + 3])
            self.receive(*p.encode(p.Command(g, self._next(0x100 + g), e)))

    def step(self) -> list[tuple[int, bytes]]:
        a, b = self.py.step(), self.c.step()
        assert a == b, f"cycle {self.py.cycle - 1}: frames differ\npy {a}\nc  {b}"
        info = self.c.info()
        q, v = self.py.plant.q, self.py.plant.v
        dq = max(abs(x - y) for x, y in zip(q, info.q, strict=True))
        dv = max(abs(x - y) for x, y in zip(v, info.v, strict=True))
        self.max_dq, self.max_dv = max(self.max_dq, dq), max(self.max_dv, dv)
        assert dq <= 1e-9 and dv <= 1e-9, (self.py.cycle, dq, dv)
        assert info.state == self.py.state and info.faults_word == self.py.faults_word
        assert list(info.counts) == self.py.counts and list(info.output) == self.py.output
        self.frames += len(a)
        return a

    def check_totals(self) -> None:
        py, c = self.py, self.c
        assert c.rejections == py.rejections and c.rejected == py.rejected
        assert c.accepted == py.accepted and c.boot_count == py.boot_count
        for name in ("frames_received", "frames_sent", "rx_dropped", "tx_dropped"):
            assert getattr(c, name) == getattr(py, name), name
        assert c.ignored_in_boot == py.ignored_in_boot and c.status() == py.status()


def _profile(cycle: int) -> list[float]:
    """A varying torque profile: sines per axis, saturating pulses, near-friction creep."""
    t = cycle * 0.002
    e = [3.0 * math.sin(2 * math.pi * (0.7 + 0.3 * k) * t + k) for k in range(6)]
    if 800 <= cycle % 1000 < 830:
        e[0] = 11.5  # accepted (limit 12), saturated by the 10 A current limit
        e[3] = -11.0
    if 1000 <= cycle < 1200:
        e[5] = 0.07  # between Coulomb and static friction: the axis must stay stuck
    return [round(x, 3) for x in e]


def _bad_frames(twin: Twin, cycle: int) -> None:
    """Rejected frames of every kind (a CRC burst above the limit among them)."""
    c = twin.counters[0x100]
    good_id, good = p.encode(p.Command(0, p.next_counter(c), (1.0, 1.0, 1.0)))
    assert twin.receive(good_id, bytes((good[0] ^ 0x5A,)) + good[1:]) == "crc"
    if cycle % 4 == 2:  # the counter-gap edges: 4 ahead is rejected, 3 ahead accepted
        c1 = twin.counters[0x101]
        assert twin.receive(*p.encode(p.Command(1, (c1 + 4) & 0xF, (0.0, 0.0, 0.0)))) == "counter"
        twin.counters[0x101] = (c1 + 3) & 0xF
        twin.receive(*p.encode(p.Command(1, twin.counters[0x101], (0.0, 0.0, 0.0))))
    if cycle % 4 == 0:
        assert twin.receive(*p.encode(p.Command(0, c, (0.0, 0.0, 0.0)))) == "counter"
        assert twin.receive(*p.encode(p.Command(1, p.next_counter(c), (12.5, 0, 0)))) in (
            "range",
            "counter",
        )
        twin.receive(good_id, good[:7])
        twin.receive(0x7FF, b"")
        twin.receive(0x100, good, is_extended_id=True)
        twin.receive(0x080, bytes(3), is_remote_frame=True)
        body = bytes(((7 << 4) | p.next_counter(twin.counters[p.ID_HEARTBEAT]), 1))
        twin.receive(p.ID_HEARTBEAT, bytes((p.frame_crc(p.ID_HEARTBEAT, body),)) + body)


def run_scenario(twin: Twin, cycles: int = 5000) -> None:
    """10 s: boot, reset, enable, torque profile, heartbeat gap, bad frames, estop, reset,
    command gap, bus errors, a reboot, disable/enable."""
    mode = M.FAULT_RESET
    for cycle in range(cycles):
        hb_gap = 1500 <= cycle < 1600
        if cycle in (60, 1610, 2720, 3050, 3600, 4020, 4400):
            mode = M.FAULT_RESET
        elif cycle in (70, 1620, 2730, 3060, 3620, 4030, 4410, 4800):
            mode = M.ENABLE
        elif cycle == 4700:
            mode = M.DISABLE
        if cycle == 3500:
            twin.heartbeat(M.ESTOP)  # at once, not on the 10-cycle grid
            mode = M.ESTOP
        if cycle == 4000:  # an e-stop with a repeated counter: honoured, counted as "counter"
            c = twin.counters[p.ID_HEARTBEAT]
            assert twin.receive(*p.encode(p.Heartbeat(c, M.ESTOP))) == "counter"
            mode = M.ESTOP
        if cycle % 10 == 0 and not hb_gap:
            version = 1 if cycle == 2300 else p.PROTOCOL_VERSION  # once a v1 host
            twin.heartbeat(mode, version)
        if 2000 <= cycle < 2040:
            _bad_frames(twin, cycle)
        if cycle == 2500:
            twin.py.set_bus_state(5, 7)
            twin.c.set_bus_state(5, 7)
        if cycle == 2600:
            twin.py.set_bus_state(0, 0)
            twin.c.set_bus_state(0, 0)
        if cycle == 4300:
            twin.py.reboot()
            twin.c.reboot()
        if not 3000 <= cycle < 3015:  # a command gap: COMMAND_TIMEOUT
            twin.command(_profile(cycle))
        twin.step()


def test_discretisation_is_the_same_to_the_bit(paths: c_target.BuildPaths) -> None:
    for params in (
        TargetConfig().plant,
        dataclasses.replace(TargetConfig().plant, current_loop_tau=0.0),
    ):
        cfg = TargetConfig(plant=params)
        d = _discretise(params, 0.002 / params.substeps)
        c = CFirmware(cfg, library=paths.library).discretisation()
        assert c == tuple(getattr(d, f.name) for f in dataclasses.fields(d))


def test_ten_second_scenario_byte_for_byte(paths: c_target.BuildPaths) -> None:
    twin = Twin(*pair())
    visited = set()
    orig_step = twin.step

    def step() -> list[tuple[int, bytes]]:
        out = orig_step()
        visited.add(twin.py.state)
        return out

    twin.step = step  # type: ignore[method-assign]
    run_scenario(twin)
    twin.check_totals()
    py = twin.py
    print(
        f"\n10 s scenario: {py.cycle} cycles, {twin.frames} frames identical, max |dq| "
        f"{twin.max_dq:.3g} rad, max |dv| {twin.max_dv:.3g} rad/s; receive results "
        f"{twin.results}; rejections {py.rejections}; states {sorted(s.name for s in visited)}"
    )
    assert visited == set(S), visited  # every state was reached
    # over the run (Firmware.rejections restarts at the reboot)
    assert twin.results["crc"] > 10 and twin.results["version"] == 1
    assert all(twin.results.get(r, 0) > 0 for r in ("counter", "range", "length", "unknown_id"))
    assert py.boot_count == 2 and py.cycle == 5000


def test_fault_injection_byte_for_byte(paths: c_target.BuildPaths) -> None:
    """Every knob that draws random numbers: the C RNG is CPython's Mersenne Twister."""
    faults = FaultInjection(
        rx_drop=0.05, tx_drop=0.1, tx_delay_cycles=2, tx_bit_flip=0.05, stuck_axis=4,
        encoder_noise_axis=1, encoder_noise_counts=30, reboot_at=2.0, seed=12345,
    )  # fmt: skip
    twin = Twin(*pair(TargetConfig(faults=faults)))
    run_scenario(twin, 1500)
    assert twin.c.faults.reboot_at is None and twin.c.boot_count == 2
    twin.py.faults.tx_delay_cycles = 0  # Firmware's knobs are mutable; CFirmware: set_faults
    twin.py.faults.encoder_noise_counts = 50_000
    twin.c.set_faults(tx_delay_cycles=0, encoder_noise_counts=50_000)
    for cycle in range(1500, 1700):
        if cycle % 10 == 0:
            twin.heartbeat(M.FAULT_RESET)
        twin.step()
    twin.check_totals()
    print(f"\nfault injection: {twin.frames} frames identical, tx_dropped {twin.py.tx_dropped}")
    assert twin.py.tx_dropped > 100 and twin.py.rx_dropped > 10
    assert twin.py.faults_word & F.ENCODER_FAULT
    with pytest.raises(ValueError, match="rx_drop"):
        twin.c.set_faults(rx_drop=2.0)
    with pytest.raises(ValueError, match="tx_delay_cycles"):
        twin.c.set_faults(tx_delay_cycles=64)  # a C capacity (README.md)


def _fuzz_frames(seed: int, command_ids_only: bool) -> list[tuple[int, bytes]]:
    """The frames of test_protocol.py's two 100k fuzz tests (same generators and seeds)."""
    rng = random.Random(seed)
    if command_ids_only:
        return [(rng.choice(p.ID_COMMAND), rng.randbytes(8)) for _ in range(100_000)]
    frames = []
    for _ in range(100_000):
        n = rng.randint(0, 8)
        frames.append((rng.randint(0, 0x7FF), rng.randbytes(n)))
    return frames


def test_fault_probabilities_are_32_bit_thresholds_alike(paths: c_target.BuildPaths) -> None:
    """The fault injection draws 32-bit integers against a threshold (no 53-bit doubles in the
    firmware's path): the C threshold of every probability is the Python firmware's."""
    import ctypes
    import random

    from hexa_hil_bridge.firmware import _threshold

    lib = ctypes.CDLL(str(paths.library))
    lib.hexa_rng_threshold.argtypes = [ctypes.c_double]
    lib.hexa_rng_threshold.restype = ctypes.c_uint32
    rng = random.Random(5)
    probs = [0.0, 1.0, 0.5, 2.0**-32, 1.0 - 2.0**-40, *(rng.random() for _ in range(2000))]
    assert [lib.hexa_rng_threshold(x) for x in probs] == [_threshold(x) for x in probs]
    assert _threshold(1.0) == 2**32 - 1 and _threshold(0.5) == 2**31 - 1


@pytest.mark.parametrize(("seed", "command_ids_only"), [(0xC0FFEE, False), (0xBADC0DE, True)])
def test_fuzz_100k_frames_same_rejections(
    paths: c_target.BuildPaths, seed: int, command_ids_only: bool
) -> None:
    py, c = pair(q0=[0.0] * 6)
    twin = Twin(py, c)
    for _ in range(51):
        twin.step()
    assert py.state == S.IDLE
    frames = _fuzz_frames(seed, command_ids_only)
    t0 = time.perf_counter()
    for n, (i, data) in enumerate(frames):
        twin.receive(i, data)
        if n % 20 == 0:
            twin.step()
            assert c.output == [0.0] * 6
    twin.step()
    twin.check_totals()
    accepted = twin.results.get(None, 0)
    print(
        f"\nfuzz seed {seed:#x}: {twin.results} in {time.perf_counter() - t0:.1f} s (both "
        f"firmwares); rejections {c.rejections}; state {c.state.name}"
    )
    assert c.rejected + accepted == 100_000
    assert c.state != S.ENABLED and c.plant.q == [0.0] * 6


def test_build_is_warning_free_with_werror(tmp_path: Path, monkeypatch) -> None:
    """A fresh build (empty cache) with the project's flags: any warning fails it."""
    for flag in ("-Wall", "-Wextra", "-Wpedantic", "-Werror", "-std=c99"):
        assert flag in c_target.CFLAGS
    monkeypatch.setenv("HEXA_CACHE_DIR", str(tmp_path))
    built = c_target.build(force=True)
    assert built.library.is_file() and os.access(built.executable, os.X_OK)
    assert built.directory.parent == tmp_path
    assert (built.codec_dir / "hexa.c").is_file()  # generated from the DBC at build time
    assert c_target.build() == built  # the same sources: the cached build


def _sanitizer_runtime_ok(tmp_path: Path) -> bool:
    src = tmp_path / "probe.c"
    src.write_text("int main(void) { return 0; }\n")
    exe = tmp_path / "probe"
    cmd = [str(GCC), "-fsanitize=address,undefined", "-o", str(exe), str(src)]
    return (
        subprocess.run(cmd, capture_output=True).returncode == 0
        and subprocess.run([str(exe)], capture_output=True).returncode == 0
    )


def test_driver_under_address_and_undefined_sanitizers(
    paths: c_target.BuildPaths, tmp_path: Path
) -> None:
    if not _sanitizer_runtime_ok(tmp_path):
        pytest.skip("gcc here has no ASan/UBSan runtime (libasan/libubsan)")
    src = c_target.source_dir()
    exe = tmp_path / "fuzz_main"
    dyn = c_build.dynamics_dir()
    sources = [paths.codec_dir / "hexa.c", *(src / n for n in c_build.CORE_SOURCES)]
    sources += [dyn / n for n in c_build.DYNAMICS_SOURCES]
    cmd = [str(GCC), *c_target.CFLAGS, "-O1", "-g"]
    cmd += ["-fsanitize=address,undefined", "-fno-omit-frame-pointer"]
    cmd += ["-I", str(paths.codec_dir), "-I", str(src), "-I", str(dyn), "-o", str(exe)]
    cmd += [*map(str, sources), str(src / "fuzz_main.c"), "-lm"]
    built = subprocess.run(cmd, capture_output=True, text=True)
    assert built.returncode == 0, built.stderr
    env = dict(os.environ)
    env["ASAN_OPTIONS"] = "detect_leaks=1:abort_on_error=1"
    env["UBSAN_OPTIONS"] = "halt_on_error=1:print_stacktrace=1"
    run = subprocess.run(
        [str(exe), "5000", "7"], capture_output=True, text=True, env=env, timeout=120
    )
    print(run.stdout.strip())
    assert run.returncode == 0, run.stdout + run.stderr
    assert "runtime error" not in run.stderr and "Sanitizer" not in run.stderr, run.stderr
    assert "failures 0" in run.stdout


# ---------------------------------------------------------------- the executable over hexa_ipc


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


class IpcHost:
    """A host on the hexa_ipc bus: heartbeat, commands, decoded target frames."""

    def __init__(self, bus: can.BusABC) -> None:
        self.bus = bus
        self.hb = 0
        self.cmd = [0, 0]
        self.status: list[p.Status] = []
        self.feedback: list[p.Feedback] = []
        self.ids: list[int] = []  #: every frame's id, in the order received

    def send(self, msg: p.Message) -> None:
        i, d = p.encode(msg)
        self.bus.send(can.Message(arbitration_id=i, data=d, is_extended_id=False))

    def heartbeat(self, mode: M) -> None:
        self.hb = p.next_counter(self.hb)
        self.send(p.Heartbeat(self.hb, mode))

    def commands(self, efforts) -> None:
        for g in (0, 1):
            self.cmd[g] = p.next_counter(self.cmd[g])
            self.send(p.Command(g, self.cmd[g], tuple(efforts[3 * g : 3 * g + 3])))

    def drain(self) -> None:
        while (m := self.bus.recv(0.0)) is not None:
            msg = p.decode(m.arbitration_id, bytes(m.data))
            self.ids.append(m.arbitration_id)
            if isinstance(msg, p.Status):
                self.status.append(msg)
            elif isinstance(msg, p.Feedback):
                self.feedback.append(msg)

    def run(self, seconds: float, mode: M | None, efforts=(0.0,) * 6) -> None:
        """A 500 Hz host loop on absolute deadlines: commands every 2 ms, heartbeat every 20."""
        t0 = time.monotonic()
        k = 0
        while (now := time.monotonic()) - t0 < seconds:
            deadline = t0 + k * 0.002
            if deadline > now:
                time.sleep(deadline - now)
            if mode is not None:
                if k % 10 == 0:
                    self.heartbeat(mode)
                self.commands(efforts)
            self.drain()
            k += 1


def test_executable_over_hexa_ipc(
    paths: c_target.BuildPaths, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))  # the channel directory: both sides
    channel = f"c_target_test_{os.getpid()}"
    # Watchdogs longer than the defaults: this Python host's sleep jitter must not trip them.
    fw = FirmwareConfig(command_timeout=0.1, heartbeat_timeout=0.5)
    config = c_target.write_config(TargetConfig(firmware=fw), tmp_path / "target.cfg")
    register_ipc()
    bus = can.Bus(interface=IPC, channel=channel)
    cmd = [str(paths.executable), "--interface", "hexa_ipc", "--channel", channel]
    cmd += ["--config", str(config), "--stats-file", str(tmp_path / "stats.json")]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        host = IpcHost(bus)
        host.run(0.5, None)  # peers find each other (0.2 s refresh); the target boots
        assert proc.poll() is None, proc.communicate()
        host.status.clear()
        host.feedback.clear()
        host.ids.clear()
        t0 = time.monotonic()
        cpu0 = _cpu_seconds(proc.pid)
        host.run(1.0, None)  # idle, listening: status at the DBC's 40 ms, feedback every 2 ms
        cpu = (_cpu_seconds(proc.pid) - cpu0) / (time.monotonic() - t0)
        n_status = len(host.status)
        # The cadence in the target's own cycles, not in this process's wall time: a status
        # frame every 20 cycles (40 ms), so 20 feedback frames of each axis between two, and
        # every status counter one ahead of the last (none lost)
        assert n_status >= 5 and host.status[-1].state == S.IDLE, host.status[-3:]
        assert host.status[-1].faults == F.REBOOTED
        ids = host.ids
        marks = [i for i, a in enumerate(ids) if a == p.ID_STATUS]
        between = [sum(1 for a in ids[i:j] if a == p.ID_FEEDBACK[0]) for i, j in
                   itertools.pairwise(marks)]  # fmt: skip
        assert between == [20] * (n_status - 1), between
        assert all(
            b.counter == p.next_counter(a.counter)
            for a, b in itertools.pairwise(host.status)
        ), [s.counter for s in host.status]
        host.run(0.1, M.FAULT_RESET)
        host.run(0.1, M.ENABLE)
        host.feedback.clear()
        host.run(0.5, M.ENABLE, efforts=(1.0, 0.0, 0.0, 0.0, 0.0, -1.0))
        host.run(0.1, M.DISABLE)
        host.drain()
        enabled = [f for f in host.feedback if f.flags & A.ENABLED]
        assert len(enabled) > 6 * 10, len(enabled)  # (how many: how long the host kept up)
        assert any(s.state == S.ENABLED for s in host.status), host.status[-3:]
        # the commands reached the plant: +1 N·m turns axis 0 up, -1 N·m axis 5 down
        for axis, sign in ((0, 1), (5, -1)):
            counts = [f.position_counts for f in enabled if f.axis == axis]
            assert sign * (counts[-1] - counts[0]) > 0, (axis, counts[0], counts[-1])
        # (its CPU is a figure of this machine: printed, the benchmarks' business)
        print(
            f"\nhexa_target over hexa_ipc: {n_status} status frames in 1 s, CPU {100 * cpu:.1f} %"
            f" of a core while idle at 500 Hz; {len(enabled)} feedback frames while ENABLED"
        )
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        bus.shutdown()
    assert proc.returncode == 0, err
    assert out.count("\n") == 1 and out.startswith("hexa_target: ") and "frames sent" in out, out
    assert "rejected 0" in out and "state IDLE" in out, out
    print(out.strip())
    stats = json.loads((tmp_path / "stats.json").read_text())
    assert stats["state"] == "IDLE" and stats["frames_sent"] > 6 * 500 and stats["missed"] == 0
