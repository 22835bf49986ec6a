"""can_tap: a passive process on the bus records every frame, both ways, with the bus timestamps."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest
from rosbags.highlevel import AnyReader

from hexa_hil_bridge import protocol as p
from hexa_hil_bridge.can_tap import main
from hexa_hil_bridge.ipc_bus import INTERFACE, register
from hexa_hil_bridge.target_sim import TargetConfig, TargetSim


@pytest.fixture(autouse=True)
def _runtime_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))  # the channel directories live here


def _start_tap(path: Path, channel: str) -> subprocess.Popen[str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "hexa_hil_bridge.can_tap", "--interface", INTERFACE,
         "--channel", channel, "--path", str(path), "--stem", "tap"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ),
    )  # fmt: skip
    assert proc.stdout is not None
    line = proc.stdout.readline()
    assert line.startswith("can_tap: recording hexa_ipc"), (line, proc.stderr.read())
    return proc


def test_the_tap_records_host_and_target_frames_from_another_process(tmp_path: Path) -> None:
    register()
    channel = f"tap{os.getpid()}"
    tap = _start_tap(tmp_path / "bags", channel)
    host = can.Bus(interface=INTERFACE, channel=channel)
    target_bus = can.Bus(interface=INTERFACE, channel=channel)
    sim = TargetSim(target_bus, TargetConfig())
    sent: list[tuple[int, bytes, float]] = []
    try:
        time.sleep(0.3)  # the senders' peer lists refresh every 0.2 s
        for i in range(200):
            hb = p.encode(p.Heartbeat(i % 16, p.Mode.DISABLE))
            host.send(can.Message(arbitration_id=hb[0], data=hb[1], is_extended_id=False))
            sim.step()
            time.sleep(0.001)
        # what the host heard from the target, for comparison with the tap's rx topic
        while (m := host.recv(0.2)) is not None:
            sent.append((m.arbitration_id, bytes(m.data), m.timestamp))
    finally:
        host.shutdown()
        target_bus.shutdown()
        tap.send_signal(signal.SIGTERM)
        out, err = tap.communicate(timeout=10)
    assert tap.returncode == 0, err
    assert "can_tap: " in out and "dropped 0" in out, out
    files = sorted((tmp_path / "bags").glob("tap_*.mcap"))
    assert len(files) == 1
    got: dict[str, list[tuple[int, bytes, float]]] = {"/hexa/can/rx": [], "/hexa/can/tx": []}
    with AnyReader(files) as r:
        for conn, _t, raw in r.messages():
            m = r.deserialize(raw, conn.msgtype)
            stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
            assert m.header.frame_id == channel and m.is_rx == (conn.topic == "/hexa/can/rx")
            got[conn.topic].append((m.id, bytes(m.data), stamp))
    assert len(got["/hexa/can/tx"]) == 200
    assert {i for i, _, _ in got["/hexa/can/tx"]} == {p.ID_HEARTBEAT}
    # every target frame the host received, with the same bytes and the sender's timestamp
    assert len(got["/hexa/can/rx"]) == len(sent) >= 200 * 6
    for (i, d, t), (gi, gd, gt) in zip(sent, got["/hexa/can/rx"], strict=True):
        assert (i, d) == (gi, gd) and abs(t - gt) < 1e-6


def test_a_bad_path_or_bus_is_refused_with_the_reason(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["--interface", INTERFACE, "--channel", "x", "--path", str(blocker)]) == 2
    assert "cannot record into" in capsys.readouterr().err
    assert main(["--interface", INTERFACE, "--channel", "a/b", "--path", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "cannot open hexa_ipc a/b: hexa_ipc channel must be a plain name" in err
    assert main(["--duration", "-1"]) == 2
    assert "must be >= 0" in capsys.readouterr().err


def test_the_tap_on_a_python_can_bus_takes_the_message_path(tmp_path: Path) -> None:
    """A bus without the raw API (python-can virtual here, SocketCAN on a machine): the same
    records, flags included."""
    import threading

    from hexa_hil_bridge.can_tap import CanTap
    from hexa_recording.can_record import CanRecorder

    channel = f"tapv{os.getpid()}"
    tx, rx = can.Bus(interface="virtual", channel=channel), can.Bus(interface="virtual",
                                                                    channel=channel)  # fmt: skip
    rec = CanRecorder(tmp_path, {"node": "test"}, stem="v")
    tap = CanTap(rx, rec)
    thread = threading.Thread(target=tap.run, args=(5.0,))
    thread.start()
    try:
        tx.send(can.Message(arbitration_id=p.ID_HEARTBEAT, data=b"\x01\x02\x03",
                            is_extended_id=False))  # fmt: skip
        tx.send(can.Message(arbitration_id=0x1ABCDE, data=b"\x09", is_extended_id=True))
        time.sleep(0.3)
    finally:
        tap.stop()
        thread.join(5.0)
        rec.close()
        tx.shutdown()
        rx.shutdown()
    assert tap.frames == 2 and tap.tx_frames == 1
    with AnyReader(sorted(tmp_path.glob("v_*.mcap"))) as r:
        got = [r.deserialize(raw, c.msgtype) for c, _t, raw in r.messages()]
    assert [(m.id, m.is_extended, m.is_rx) for m in got] == [
        (p.ID_HEARTBEAT, False, False),
        (0x1ABCDE, True, True),
    ]
