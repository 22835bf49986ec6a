"""rosbag2-compatible MCAP writer (ROS-free core of the recorder).

Writes what ``ros2 bag record -s mcap`` writes, on the ``mcap`` package: profile ``ros2``, one
schema per message type (encoding ``ros2msg``, the full dependency text built from the installed
``.msg`` files), channels with message encoding ``cdr`` and the ``offered_qos_profiles`` metadata,
messages with ``log_time`` = receive time and ``publish_time`` = send time (ns since the epoch),
zstd-compressed chunks, a ``hexa`` metadata record with the run metadata at the start of each file
and the ``rosbag2`` metadata record (``serialized_metadata``) when a file is closed.

Crash safety: the open chunk is written out and the stream flushed at least every
``flush_period_s`` (on :meth:`McapBagWriter.write` and :meth:`McapBagWriter.poll`), so after a
SIGKILL the file reads back (with a reader that tolerates a missing summary) up to the last flush.

Rotation: a new file (``<stem>_<index>.mcap``, as rosbag2 names its splits) once the current one
reaches ``max_bytes`` or has been open ``max_seconds``.

Nothing is overwritten: the first file's index follows the highest ``<stem>_<index>.mcap``
already in the directory (:attr:`McapBagWriter.notices` says so), and a file is created
exclusively. An open file holds an exclusive ``flock``, taken before the file appears under its
name, so that :mod:`~hexa_recording.bag_recover` never touches a file a live writer holds; at
the first open, unfinished files nobody holds (a writer killed with SIGKILL) are recovered
(:attr:`McapBagWriter.recovered`).

Failures (unwritable path, full disk, any I/O error) raise :class:`RecorderError` once; the writer
then stops (``failed`` is true, later calls do nothing and never raise) so that the caller, a
control loop, keeps running.
"""

from __future__ import annotations

import errno
import fcntl
import os
import re
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import mcap
import yaml
from mcap.writer import CompressionType, Writer

from .bag_format import RecorderError, rosbag2_metadata_yaml
from .bag_recover import recover_unfinished

__all__ = [
    "SEPARATOR",
    "McapBagWriter",
    "QosEntry",
    "RecorderError",
    "ament_prefixes",
    "find_msg_file",
    "message_definition",
    "qos_profiles_yaml",
    "rosbag2_metadata_yaml",
]

#: The line rosbag2 puts before each dependency of a ``ros2msg`` schema.
SEPARATOR = "=" * 80
#: ROS 2 .msg primitive types (no .msg file of their own).
PRIMITIVES = frozenset(
    "bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64 "
    "string wstring".split()
)
_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
    "": CompressionType.NONE,
}
_INFINITE = {"sec": 9223372036, "nsec": 854775807}  # rmw's "infinite"/default duration


# --------------------------------------------------------------------------------------------
# Message definitions
# --------------------------------------------------------------------------------------------


def ament_prefixes(extra: Iterable[str | Path] = ()) -> list[Path]:
    """Install prefixes to search for ``share/<pkg>/msg/<Type>.msg``: ``extra`` first, then
    ``AMENT_PREFIX_PATH`` (the venv root and the colcon ``install/`` prefixes)."""
    paths = [Path(p) for p in extra]
    paths += [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return paths


def _split_type(type_name: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` → (pkg, Type)."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise RecorderError(f"not a message type name: {type_name!r} (expected pkg/msg/Type)")


def find_msg_file(type_name: str, prefixes: Sequence[Path] | None = None) -> Path:
    """The installed ``.msg`` file of ``type_name`` (first prefix that has it)."""
    pkg, name = _split_type(type_name)
    search = list(prefixes) if prefixes is not None else ament_prefixes()
    for prefix in search:
        # Only packages registered in the ament index (as rosidl installs them) count.
        candidate = prefix / "share" / pkg / "msg" / f"{name}.msg"
        if candidate.is_file():
            return candidate
    raise RecorderError(
        f"no message definition for {type_name}: share/{pkg}/msg/{name}.msg not found under "
        f"{[str(p) for p in search]} (is the package built and AMENT_PREFIX_PATH set?)"
    )


_BOUND = re.compile(r"<=\d+$")


def _dependencies(text: str, package: str) -> list[str]:
    """Field types of a .msg text that are messages, as ``pkg/Type``, in order of appearance."""
    deps: list[str] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]
        field_type = field_type.split("[", 1)[0]  # arrays: T[], T[3], T[<=3]
        field_type = _BOUND.sub("", field_type)  # bounded strings: string<=10
        if field_type in PRIMITIVES:
            continue
        if "/" in field_type:
            pkg, name = _split_type(field_type)
        else:
            pkg, name = package, field_type
        dep = f"{pkg}/{name}"
        if dep not in deps:
            deps.append(dep)
    return deps


def message_definition(type_name: str, prefixes: Sequence[Path] | None = None) -> str:
    """The complete ``ros2msg`` definition of ``type_name``, as rosbag2 writes it.

    The root .msg text (comments kept), then, depth first in order of appearance, each
    dependency once: a line of 80 ``=``, a line ``MSG: pkg/Type``, and its .msg text.
    """
    pkg, name = _split_type(type_name)
    root = f"{pkg}/{name}"
    seen = {root}
    parts: list[str] = []

    def add(type_pkg: str, text: str) -> None:
        parts.append(text if text.endswith("\n") or not text else text + "\n")
        for dep in _dependencies(text, type_pkg):
            if dep in seen:
                continue
            seen.add(dep)
            dep_text = find_msg_file(dep, prefixes).read_text(encoding="utf-8")
            parts.append(f"{SEPARATOR}\nMSG: {dep}\n")
            add(dep.split("/")[0], dep_text)

    add(pkg, find_msg_file(type_name, prefixes).read_text(encoding="utf-8"))
    return "".join(parts)


# --------------------------------------------------------------------------------------------
# QoS metadata
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class QosEntry:
    """One offered QoS profile (of one publisher), as rosbag2 records it."""

    reliability: str = "reliable"  # reliable | best_effort
    durability: str = "volatile"  # volatile | transient_local
    history: str = "keep_last"  # keep_last | keep_all
    depth: int = 10

    def as_dict(self) -> dict[str, Any]:
        """The rosbag2 (Jazzy, metadata version 9) dictionary of this profile."""
        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": dict(_INFINITE),
            "lifespan": dict(_INFINITE),
            "liveliness": "automatic",
            "liveliness_lease_duration": dict(_INFINITE),
            "avoid_ros_namespace_conventions": False,
        }


def qos_profiles_yaml(profiles: Sequence[QosEntry] = (QosEntry(),)) -> str:
    """The ``offered_qos_profiles`` channel metadata: a YAML list, one entry per publisher."""
    return yaml.safe_dump([p.as_dict() for p in profiles], sort_keys=False)


# --------------------------------------------------------------------------------------------
# The writer
# --------------------------------------------------------------------------------------------


@dataclass
class _Topic:
    name: str
    type_name: str
    definition: str
    qos_yaml: str
    qos: list[dict[str, Any]]
    count: int = 0  # in the current file
    channel_id: int = 0  # in the current file


def _create_locked(path: Path) -> IO[bytes]:
    """``path`` created exclusively, already under an exclusive flock when it appears under its
    name (made as a hidden temporary name, locked, then hard-linked: a link never replaces)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.new")
    stream = open(tmp, "xb")  # noqa: SIM115 (the writer owns it)
    try:
        try:
            fcntl.flock(stream.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS):
                raise  # a file system without flock: record all the same, unlocked
        os.link(tmp, path)
    except BaseException:
        stream.close()
        raise
    finally:
        tmp.unlink(missing_ok=True)
    return stream


class McapBagWriter:
    """Writes serialized (CDR) messages into rosbag2-compatible MCAP files, with rotation.

    :param directory: output directory (created if missing).
    :param stem: file name stem; files are ``<stem>_<index>.mcap``.
    :param max_bytes: rotate once a file reaches this size (0: never).
    :param max_seconds: rotate once a file has been open this long (0: never).
    :param chunk_size: uncompressed chunk size (bytes) at which a chunk is written out.
    :param flush_period_s: the open chunk is written out and flushed at least this often.
    :param compression: ``zstd`` (default), ``lz4`` or ``none``.
    :param run_metadata: key/values of the ``hexa`` metadata record (geometry, gains, DBC hash,
        versions, parameters), written at the start of every file.
    :param prefixes: install prefixes for the .msg files (default: AMENT_PREFIX_PATH).
    :param opener: opens a file for binary writing (tests inject failures here).
    :param clock: monotonic clock (s) for the flush and rotation periods.
    """

    def __init__(
        self,
        directory: str | Path,
        stem: str = "hexa",
        *,
        max_bytes: int = 0,
        max_seconds: float = 0.0,
        chunk_size: int = 1 << 20,
        flush_period_s: float = 1.0,
        compression: str = "zstd",
        run_metadata: Mapping[str, str] | None = None,
        prefixes: Sequence[Path] | None = None,
        opener: Callable[[Path], IO[bytes]] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if compression not in _COMPRESSION:
            raise ValueError(f"compression must be one of zstd, lz4, none, not {compression!r}")
        self.directory = Path(directory)
        self.stem = stem
        self.max_bytes = int(max_bytes)
        self.max_seconds = float(max_seconds)
        self.chunk_size = int(chunk_size)
        if self.max_bytes > 0:  # a chunk much larger than a split would overshoot it
            self.chunk_size = max(4096, min(self.chunk_size, self.max_bytes // 4))
        self.flush_period_s = float(flush_period_s)
        self.compression = compression
        self.run_metadata = {str(k): str(v) for k, v in (run_metadata or {}).items()}
        self.prefixes = list(prefixes) if prefixes is not None else None
        self._opener = opener
        self._clock = clock
        self._lock = threading.RLock()
        self._topics: dict[str, _Topic] = {}
        self._extra_metadata: dict[str, dict[str, str]] = {}
        self._stream: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._index = 0
        self._opened_at = 0.0
        self._last_flush = 0.0
        self._first_ns = 0
        self._last_ns = 0
        #: every file started, in order
        self.files: list[Path] = []
        #: messages written (all files)
        self.message_count = 0
        #: messages given after a failure (not written)
        self.dropped = 0
        #: the failure that stopped the writer, if any
        self.error: RecorderError | None = None
        #: what the caller should tell the user (existing files kept, files recovered)
        self.notices: list[str] = []
        #: unfinished files found and recovered at the first open (bag_recover reports)
        self.recovered: list[Any] = []
        self._closed = False

    # -- state ----------------------------------------------------------------------------

    @property
    def failed(self) -> bool:
        """True once recording has stopped on an error."""
        return self.error is not None

    @property
    def current_file(self) -> Path | None:
        """The file being written, if any."""
        return self.files[-1] if self._writer is not None and self.files else None

    @property
    def topics(self) -> list[str]:
        """Topics added so far."""
        return list(self._topics)

    # -- public API -----------------------------------------------------------------------

    def add_topic(
        self,
        topic: str,
        type_name: str,
        qos: Sequence[QosEntry] = (QosEntry(),),
        definition: str | None = None,
    ) -> None:
        """Declare ``topic`` of ``type_name`` (``pkg/msg/Type``) before writing to it.

        :raises RecorderError: no .msg definition found, or the file cannot be written.
        """
        with self._lock:
            if self._closed or self.failed:
                return
            if topic in self._topics:
                return
            if definition is None:
                definition = message_definition(type_name, self.prefixes)
            pkg, name = _split_type(type_name)
            entry = _Topic(
                topic,
                f"{pkg}/msg/{name}",
                definition,
                qos_profiles_yaml(qos),
                [q.as_dict() for q in qos],
            )
            self._topics[topic] = entry
            if self._writer is not None:
                self._guard(self._register, entry)

    def add_metadata(self, name: str, values: Mapping[str, str]) -> None:
        """A metadata record ``name`` written now into the open file and at the start of every
        later file (rotation). ``hexa`` and ``rosbag2`` are taken; a second call with the same
        name replaces the values for later files (the open one then holds both records).

        :raises ValueError: ``name`` is empty, ``hexa`` or ``rosbag2``.
        :raises RecorderError: the file cannot be written.
        """
        if not name or name in ("hexa", "rosbag2"):
            raise ValueError(f"metadata name must not be empty, 'hexa' or 'rosbag2': {name!r}")
        record = {str(k): str(v) for k, v in values.items()}
        with self._lock:
            if self._closed or self.failed:
                return
            self._extra_metadata[name] = record
            if self._writer is not None:
                self._guard(self._writer.add_metadata, name, record)

    def write(
        self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None
    ) -> None:
        """Write one serialized message (``log_time`` = receive time, ``publish_time`` = send
        time, ns since the epoch; without a send time, the receive time).

        :raises RecorderError: on the first I/O failure (afterwards: dropped silently).
        :raises KeyError: ``topic`` was not added.
        """
        with self._lock:
            if self._closed or self.failed:
                self.dropped += 1
                return
            entry = self._topics[topic]
            self._guard(self._write, entry, data, log_time_ns, publish_time_ns)

    def start(self) -> None:
        """Open the first file now (otherwise the first :meth:`write` does), so that an
        unwritable path is reported before any message arrives.

        :raises RecorderError: the file cannot be created.
        """
        with self._lock:
            if self._closed or self.failed or self._writer is not None:
                return
            self._guard(self._open)

    def poll(self) -> None:
        """Flush and rotate when due (call this periodically when messages may stop)."""
        with self._lock:
            if self._closed or self.failed or self._writer is None:
                return
            self._guard(self._maybe_flush_or_rotate)

    def flush(self) -> None:
        """Write out the open chunk and flush the stream now."""
        with self._lock:
            if self._closed or self.failed or self._writer is None:
                return
            self._guard(self._flush)

    def close(self) -> None:
        """Finish the current file (summary, ``rosbag2`` record). Idempotent; never raises
        after a failure; raises :class:`RecorderError` if finishing the file fails."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if self.failed:
                return
            self._guard(self._finish)

    def __enter__(self) -> McapBagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- internals (called with the lock held) --------------------------------------------

    def _guard(self, fn: Callable[..., None], *args: Any) -> None:
        try:
            fn(*args)
        except RecorderError as exc:
            self._stop(exc)
            raise
        except (OSError, ValueError) as exc:
            where = self.files[-1] if self.files else self.directory
            err = RecorderError(f"recording to {where} failed: {exc}; recording stopped")
            self._stop(err)
            raise err from exc

    def _stop(self, err: RecorderError) -> None:
        self.error = err
        self._writer = None
        stream, self._stream = self._stream, None
        if stream is not None:
            try:
                stream.close()
            except (OSError, ValueError):
                pass  # the buffered bytes cannot be written either

    def _path(self, index: int) -> Path:
        return self.directory / f"{self.stem}_{index}.mcap"

    def _open(self) -> None:
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RecorderError(
                f"cannot create the recording directory {self.directory}: {exc}"
            ) from exc
        if not self.files:
            self._first_open()
        for _ in range(1000):  # another writer of the same stem may take an index first
            path = self._path(self._index)
            try:
                self._stream = self._opener(path) if self._opener else _create_locked(path)
                break
            except FileExistsError:
                self._index += 1  # never overwritten: the next index
            except OSError as exc:
                raise RecorderError(f"cannot open {path} for writing: {exc}") from exc
        else:
            raise RecorderError(f"no free file name {self.stem}_N.mcap in {self.directory}")
        self.files.append(path)
        writer = Writer(
            self._stream,
            chunk_size=self.chunk_size,
            compression=_COMPRESSION[self.compression],
        )
        writer.start(profile="ros2", library=f"hexa mcap_writer (mcap {mcap.__version__})")
        self._stream.flush()  # the magic and header on disk now: a kill at once leaves a bag
        self._writer = writer
        self._first_ns = self._last_ns = 0
        if self.run_metadata:
            writer.add_metadata("hexa", self.run_metadata)
        for name, record in self._extra_metadata.items():
            writer.add_metadata(name, record)
        for entry in self._topics.values():
            entry.count = 0
            self._register(entry)
        self._opened_at = self._last_flush = self._clock()

    def _first_open(self) -> None:
        """Recover what a killed writer left, then start after the existing files of the stem."""
        # only this writer's own stem: another program's unfinished file may be live (a writer
        # that takes no flock, e.g. ros2 bag record) and is not ours to rewrite
        for report in recover_unfinished(self.directory, f"{self.stem}_*.mcap"):
            self.recovered.append(report)
            self.notices.append(str(report))
        taken = [
            int(m.group(1))
            for f in self.directory.iterdir()
            if (m := re.fullmatch(re.escape(self.stem) + r"_(\d+)\.mcap", f.name))
        ]
        if taken:
            self._index = max(taken) + 1
            self.notices.append(
                f"{self.directory} already holds {len(taken)} file(s) named {self.stem}_N.mcap: "
                f"this recording starts at {self._path(self._index).name} (nothing is overwritten)"
            )

    def _register(self, entry: _Topic) -> None:
        assert self._writer is not None
        schema_id = self._writer.register_schema(
            name=entry.type_name, encoding="ros2msg", data=entry.definition.encode()
        )
        entry.channel_id = self._writer.register_channel(
            topic=entry.name,
            message_encoding="cdr",
            schema_id=schema_id,
            metadata={"offered_qos_profiles": entry.qos_yaml},
        )

    def _write(
        self, entry: _Topic, data: bytes, log_time_ns: int, publish_time_ns: int | None
    ) -> None:
        if self._writer is None:
            self._open()
        else:
            self._maybe_flush_or_rotate()
        writer = self._writer
        assert writer is not None
        writer.add_message(
            channel_id=entry.channel_id,
            log_time=log_time_ns,
            data=data,
            publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
            sequence=entry.count,
        )
        entry.count += 1
        self.message_count += 1
        if not self._first_ns or log_time_ns < self._first_ns:
            self._first_ns = log_time_ns
        self._last_ns = max(self._last_ns, log_time_ns)

    def _maybe_flush_or_rotate(self) -> None:
        now = self._clock()
        assert self._stream is not None
        too_big = self.max_bytes > 0 and self._stream.tell() >= self.max_bytes
        too_old = self.max_seconds > 0 and now - self._opened_at >= self.max_seconds
        if too_old and not any(t.count for t in self._topics.values()):
            self._opened_at, too_old = now, False  # no empty splits
        if too_big or too_old:
            self._finish()
            self._index += 1
            self._open()
        elif now - self._last_flush >= self.flush_period_s:
            self._flush()

    def _flush(self) -> None:
        assert self._writer is not None
        self._writer.flush()
        self._last_flush = self._clock()

    def _rosbag2_yaml(self) -> str:
        """The ``serialized_metadata`` of the ``rosbag2`` record (rosbag2 metadata v9)."""
        return rosbag2_metadata_yaml(
            self.files[-1].name,
            [(t.name, t.type_name, t.qos, t.count) for t in self._topics.values()],
            self._first_ns,
            self._last_ns,
            self.run_metadata,
        )

    def _finish(self) -> None:
        writer, stream = self._writer, self._stream
        if writer is None or stream is None:
            return
        writer.add_metadata(
            "rosbag2",
            {"serialization_format": "cdr", "serialized_metadata": self._rosbag2_yaml()},
        )
        writer.finish()
        self._writer = None
        self._stream = None
        stream.close()
