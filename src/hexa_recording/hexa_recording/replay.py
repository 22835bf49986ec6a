"""ROS-free core of ``replay``: read an MCAP bag in log-time order and schedule it on the clock.

:func:`bag_files` resolves a bag (one file, a directory of rotated ``<stem>_<index>.mcap`` files,
or a list of files) into its files in order; :func:`read_bag` yields every message as a
:class:`BagMessage` (topic, type name, serialized bytes, ``log_time`` ns) in log-time order across
all of them; :func:`bag_info` gives the time range, topics and types. :func:`deadline` maps a log
time to a play time (seconds after the start of playback) for a ``rate`` and ``start_offset``;
:func:`play` runs the schedule with an injectable clock and sleep, calling ``publish`` for each
message at its absolute deadline (sleeping to the deadline, never accumulating drift), optionally
looping. Nothing here imports ROS.
"""

from __future__ import annotations

import heapq
import itertools
import re
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader

from .errors import RecordingError

__all__ = [
    "BagInfo",
    "BagMessage",
    "PlayStats",
    "ReplayError",
    "bag_files",
    "bag_info",
    "deadline",
    "play",
    "read_bag",
    "validate",
]

#: Longest single sleep (s), so that a stop request is seen promptly.
MAX_SLEEP_S = 0.05


class ReplayError(RecordingError, ValueError):
    """Bad bag or bad arguments (missing file, rate <= 0, offset beyond the bag, ...)."""


@dataclass(frozen=True)
class BagMessage:
    """One recorded message."""

    topic: str
    type_name: str
    data: bytes
    log_time_ns: int


@dataclass
class BagInfo:
    """What a bag holds (after the topic filter)."""

    files: list[Path]
    start_ns: int = 0
    end_ns: int = 0
    message_count: int = 0
    #: topic → type name (schema name, e.g. ``sensor_msgs/msg/JointState``)
    types: dict[str, str] = field(default_factory=dict)
    #: topic → message count
    counts: dict[str, int] = field(default_factory=dict)
    #: topic → ``offered_qos_profiles`` channel metadata (YAML), when recorded
    qos: dict[str, str] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        return max(0, self.end_ns - self.start_ns) / 1e9


def _natural_key(path: Path) -> list[object]:
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", path.name)]


def bag_files(bag: str | Path | Sequence[str | Path]) -> list[Path]:
    """The MCAP files of ``bag``, in order: a file; a directory (its ``*.mcap`` files, in
    natural order of their names, so ``x_2`` before ``x_10``); or a list of files/directories.

    :raises ReplayError: a path is missing, or a directory holds no ``.mcap`` file.
    """
    items = [bag] if isinstance(bag, (str, Path)) else list(bag)
    if not items:
        raise ReplayError("no bag given")
    files: list[Path] = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            found = sorted(path.glob("*.mcap"), key=_natural_key)
            if not found:
                raise ReplayError(f"bag directory {path} holds no .mcap file")
            files += found
        elif path.is_file():
            files.append(path)
        else:
            raise ReplayError(f"bag not found: {path}")
    return files


def _iter_file(
    path: Path, index: int, topics: Sequence[str] | None, start_ns: int | None
) -> Iterator[tuple[int, int, int, BagMessage]]:
    """(log_time, file index, sequence in file, message) of one file, in log-time order. A
    truncated file (recorder killed) is read up to where it breaks."""
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        wanted = list(topics) if topics else None
        seq = 0
        try:
            for schema, channel, message in reader.iter_messages(
                topics=wanted, log_time_order=True, starting_at=start_ns
            ):
                type_name = schema.name if schema is not None else ""
                yield (
                    message.log_time,
                    index,
                    seq,
                    BagMessage(channel.topic, type_name, bytes(message.data), message.log_time),
                )
                seq += 1
        except (McapError, EOFError, ValueError):
            return  # truncated tail: what was read is what the file holds


def read_bag(
    files: Sequence[Path], topics: Sequence[str] | None = None, start_ns: int | None = None
) -> Iterator[BagMessage]:
    """Every message of ``files`` (whose topic is in ``topics``; empty/None: all; logged at or
    after ``start_ns`` if given), in log-time order across the files (ties: file order, then
    order in the file)."""
    streams = [_iter_file(p, i, topics, start_ns) for i, p in enumerate(files)]
    for _t, _i, _s, msg in heapq.merge(*streams):
        yield msg


def bag_info(files: Sequence[Path], topics: Sequence[str] | None = None) -> BagInfo:
    """Time range, topics, types and counts of ``files`` (restricted to ``topics`` if given).
    Uses the summaries when every file has one, otherwise scans the messages."""
    info = BagInfo(list(files))
    wanted = set(topics or ())
    first: int | None = None
    last: int | None = None
    for path in files:
        with open(path, "rb") as fh:
            reader = make_reader(fh)
            try:
                summary = reader.get_summary()
            except (McapError, EOFError, ValueError):
                summary = None
            if summary is not None and summary.statistics is not None and not wanted:
                stats = summary.statistics
                for cid, ch in summary.channels.items():
                    schema = summary.schemas.get(ch.schema_id)
                    info.types.setdefault(ch.topic, schema.name if schema else "")
                    info.qos.setdefault(ch.topic, ch.metadata.get("offered_qos_profiles", ""))
                    n = stats.channel_message_counts.get(cid, 0)
                    info.counts[ch.topic] = info.counts.get(ch.topic, 0) + n
                if stats.message_count:
                    lo, hi = stats.message_start_time, stats.message_end_time
                    first = lo if first is None else min(first, lo)
                    last = hi if last is None else max(last, hi)
                continue
        # No summary (truncated file) or a topic filter: scan.
        fh2 = open(path, "rb")  # noqa: SIM115
        try:
            reader = make_reader(fh2)
            try:
                for schema, ch, m in reader.iter_messages(
                    topics=list(wanted) or None, log_time_order=False
                ):
                    info.types.setdefault(ch.topic, schema.name if schema else "")
                    info.qos.setdefault(ch.topic, ch.metadata.get("offered_qos_profiles", ""))
                    info.counts[ch.topic] = info.counts.get(ch.topic, 0) + 1
                    first = m.log_time if first is None else min(first, m.log_time)
                    last = m.log_time if last is None else max(last, m.log_time)
            except (McapError, EOFError, ValueError):
                pass
        finally:
            fh2.close()
    info.start_ns = first or 0
    info.end_ns = last or 0
    info.message_count = sum(info.counts.values())
    return info


def validate(info: BagInfo, rate: float, start_offset: float) -> None:
    """:raises ReplayError: ``rate`` <= 0, a negative offset, or an offset beyond the bag."""
    if not rate > 0:
        raise ReplayError(f"rate must be > 0, not {rate}")
    if start_offset < 0:
        raise ReplayError(f"start offset must be >= 0, not {start_offset}")
    if info.message_count == 0:
        raise ReplayError("the bag holds no message (on the selected topics)")
    if start_offset > info.duration_s:
        raise ReplayError(
            f"start offset {start_offset:g} s is beyond the end of the bag "
            f"({info.duration_s:.3f} s long)"
        )


def deadline(log_time_ns: int, bag_start_ns: int, rate: float, start_offset: float = 0.0) -> float:
    """Play time (s after the start of playback) of a message logged at ``log_time_ns``."""
    return ((log_time_ns - bag_start_ns) / 1e9 - start_offset) / rate


@dataclass
class PlayStats:
    """What :func:`play` did."""

    published: int = 0
    loops: int = 0
    #: per topic
    counts: dict[str, int] = field(default_factory=dict)
    #: worst lateness of a publish call vs. its deadline (s)
    max_late_s: float = 0.0
    #: wall time from start to the last publish (s)
    elapsed_s: float = 0.0
    stopped: bool = False


def play(
    messages: Callable[[], Iterable[BagMessage]],
    publish: Callable[[BagMessage], None],
    *,
    bag_start_ns: int,
    bag_end_ns: int,
    rate: float = 1.0,
    start_offset: float = 0.0,
    loop: bool = False,
    topics: Sequence[str] = (),
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
    should_stop: Callable[[], bool] = lambda: False,
    max_loops: int = 0,
) -> PlayStats:
    """Publish ``messages()`` on schedule: the message logged at ``t`` goes out at
    ``t0 + deadline(t)`` on ``clock`` (``t0`` = clock at the call; messages before
    ``start_offset`` are skipped). With ``loop`` the bag restarts (from the offset) right after
    its last message's time, each pass ``(bag_end - bag_start - offset) / rate`` long, until
    ``should_stop()`` (or ``max_loops`` passes, if > 0). ``topics`` filters (empty: all).
    """
    if not rate > 0:
        raise ReplayError(f"rate must be > 0, not {rate}")
    wanted = set(topics)
    offset_ns = bag_start_ns + int(round(start_offset * 1e9))
    period = max(0.0, (bag_end_ns - offset_ns) / 1e9 / rate)
    stats = PlayStats()

    def selected() -> Iterator[BagMessage]:
        for msg in messages():
            if msg.log_time_ns >= offset_ns and (not wanted or msg.topic in wanted):
                yield msg

    source = selected()
    first = next(source, None)  # opens the files (and skips to the offset) before the clock starts
    t0 = base = clock()
    while True:
        for msg in itertools.chain([first] if first is not None else [], source):
            due = base + deadline(msg.log_time_ns, bag_start_ns, rate, start_offset)
            while True:
                if should_stop():
                    stats.stopped = True
                    stats.elapsed_s = clock() - t0
                    return stats
                remaining = due - clock()
                if remaining <= 0:
                    break
                sleep(min(remaining, MAX_SLEEP_S))
            stats.max_late_s = max(stats.max_late_s, clock() - due)
            publish(msg)
            stats.published += 1
            stats.counts[msg.topic] = stats.counts.get(msg.topic, 0) + 1
        stats.loops += 1
        stats.elapsed_s = clock() - t0
        if not loop or (max_loops and stats.loops >= max_loops) or should_stop():
            stats.stopped = should_stop()
            return stats
        base += period if period > 0 else 1e-3
        source = selected()
        first = next(source, None)
