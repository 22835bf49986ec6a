"""Recovery of unfinished MCAP bags: files cut at any byte, read back by indexed readers."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from hexa_recording.bag_recover import (
    MAGIC,
    RecoverError,
    is_unfinished,
    main,
    recover,
    recover_unfinished,
)
from hexa_recording.mcap_writer import McapBagWriter

T0 = 1_700_000_000_000_000_000


def _bag(directory: Path) -> tuple[Path, list[tuple[str, int, bytes]]]:
    """A finished bag of many small chunks, and its messages (topic, log time, bytes)."""
    w = McapBagWriter(directory, "b", chunk_size=2048, run_metadata={"kp": "160"})
    w.add_topic("/a", "std_msgs/msg/String")
    w.add_topic("/b", "std_msgs/msg/String")
    w.add_metadata("parameters:/x", {"p": "1"})
    sent = []
    for i in range(600):
        topic = "/a" if i % 3 else "/b"
        text = f"message {i}".encode()
        data = bytes([0, 1, 0, 0]) + (len(text) + 1).to_bytes(4, "little") + text + b"\0"
        w.write(topic, data, T0 + i * 1000)
        sent.append((topic, T0 + i * 1000, data))
    w.close()
    return w.files[0], sent


def _indexed(path: Path) -> list[tuple[str, int, bytes]]:
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_summary() is not None
        return [(c.topic, m.log_time, m.data) for _s, c, m in reader.iter_messages()]


def test_a_cut_file_recovers_to_a_prefix_at_any_cut(tmp_path: Path) -> None:
    whole, sent = _bag(tmp_path / "whole")
    data = whole.read_bytes()
    rng = np.random.default_rng(3)
    cuts = sorted({len(MAGIC) + 1, len(data) - 1, *rng.integers(8, len(data), 40).tolist()})
    seen_lost = 0
    for cut in cuts:
        path = tmp_path / f"cut_{cut}.mcap"
        path.write_bytes(data[:cut])
        assert is_unfinished(path)
        with open(path, "rb") as f, pytest.raises((McapError, OSError)):  # what users met
            make_reader(f).get_summary()
        report = recover(path)
        got = _indexed(path)
        assert got == sent[: len(got)], cut  # a prefix, exactly: nothing guessed
        assert report.messages == len(got) and report.bytes_read + report.bytes_lost == cut
        seen_lost += report.bytes_lost > 0
        assert not is_unfinished(path)
        with AnyReader([path]) as r:
            assert sum(1 for _ in r.messages()) == len(got)
        with open(path, "rb") as f:
            meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
        if got:
            assert meta["hexa"] == {"kp": "160"} and "rosbag2" in meta
    assert seen_lost  # the sample did cut inside records
    # a cut just before the closing magic still holds every message
    assert len(_indexed(tmp_path / f"cut_{len(data) - 1}.mcap")) == len(sent)


def test_recover_refuses_what_is_not_mcap(tmp_path: Path) -> None:
    p = tmp_path / "x.mcap"
    p.write_bytes(b"not a bag at all")
    assert not is_unfinished(p)
    with pytest.raises(RecoverError, match="not an MCAP file"):
        recover(p)
    assert p.read_bytes() == b"not a bag at all"


def test_finished_bags_are_left_alone(tmp_path: Path) -> None:
    whole, _ = _bag(tmp_path)
    before = whole.read_bytes()
    assert recover_unfinished(tmp_path) == []
    assert whole.read_bytes() == before


def test_the_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    whole, sent = _bag(tmp_path / "bags")
    cut = tmp_path / "bags" / "b_7.mcap"
    shutil.copyfile(whole, cut)
    with open(cut, "r+b") as f:
        f.truncate(whole.stat().st_size // 2)
    assert main(["--check", str(tmp_path / "bags")]) == 0
    out = capsys.readouterr().out
    assert f"{cut}: unfinished" in out and f"{whole}: complete" in out
    assert main([str(tmp_path / "bags")]) == 0
    assert f"recovered {cut}:" in capsys.readouterr().out
    assert 0 < len(_indexed(cut)) < len(sent)
    assert main([str(tmp_path / "missing.mcap")]) == 1
