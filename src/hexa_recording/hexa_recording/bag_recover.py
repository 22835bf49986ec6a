"""Recover MCAP bags that a killed writer left unfinished (ROS-free; ``recover`` command).

A writer killed with SIGKILL (or by a power cut) leaves a file without its summary, indexes
and ``rosbag2`` record: only a streaming reader opens it, and rosbags or an indexed reader do
not. :func:`recover` reads such a file record by record, as far as the records are whole (a
chunk counts when its CRC holds), and writes everything it read into a complete file: header,
schemas, channels, messages with their times and sequence numbers, the metadata records
(``hexa``, ``parameters:<node>``, ...), a fresh ``rosbag2`` record with the real counts, the
summary and the indexes. The original is replaced only once the new file is complete and
synced; what could not be read (the tail after the last whole record) is counted, never
guessed.

A file a live writer holds (its exclusive ``flock``, see :mod:`~hexa_recording.mcap_writer`)
is never touched. Usage::

    python -m hexa_recording.bag_recover FILE_OR_DIRECTORY...
    ros2 run hexa_recording recover FILE_OR_DIRECTORY...
"""

from __future__ import annotations

import argparse
import fcntl
import os
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.records import Attachment, Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from .bag_format import RecorderError, rosbag2_metadata_yaml

__all__ = ["MAGIC", "RecoverError", "RecoveryReport", "is_unfinished", "recover",
           "recover_unfinished"]  # fmt: skip

#: The 8 bytes an MCAP file starts and ends with.
MAGIC = b"\x89MCAP0\r\n"


class RecoverError(RecorderError):
    """A bag cannot be recovered (not an MCAP file, held by a live writer, unwritable)."""


@dataclass
class RecoveryReport:
    """What :func:`recover` did with one file."""

    path: Path
    messages: int = 0
    topics: dict[str, int] = field(default_factory=dict)
    bytes_read: int = 0  #: the file's bytes up to the end of its last whole record
    bytes_lost: int = 0  #: the bytes after that (a cut chunk or record)
    stopped_by: str = ""  #: why reading stopped before the end ("" if it read to the end)

    def __str__(self) -> str:
        why = f" ({self.stopped_by})" if self.stopped_by else ""
        return (
            f"recovered {self.path}: {self.messages} messages on {len(self.topics)} topics; "
            f"{self.bytes_lost} bytes at the end could not be read{why}"
        )


def is_unfinished(path: str | Path) -> bool:
    """True for a file that starts as MCAP but does not end with the closing magic."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            head = f.read(len(MAGIC))
            if head != MAGIC:
                return False
            f.seek(0, os.SEEK_END)
            if f.tell() < 2 * len(MAGIC):
                return True
            f.seek(-len(MAGIC), os.SEEK_END)
            return f.read(len(MAGIC)) != MAGIC
    except OSError:
        return False


def _held(stream: Any) -> bool:
    """True if a live writer holds the file (its exclusive flock), or if that cannot be known
    (no flock on this file system): then the file is left alone too."""
    try:
        fcntl.flock(stream.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        return True
    return False


def recover(path: str | Path, out: str | Path | None = None) -> RecoveryReport:
    """Rewrite the unfinished bag ``path`` as a complete one: into ``out``, or in place.

    :raises RecoverError: not an MCAP file, held by a live writer, or the new file cannot be
        written (the original is then left as it was).
    """
    src = Path(path)
    dst = Path(out) if out is not None else src
    report = RecoveryReport(src)
    tmp = dst.with_name(f".{dst.name}.{os.getpid()}.recovering")
    try:
        inp = open(src, "rb")  # noqa: SIM115 (closed below)
    except OSError as exc:
        raise RecoverError(f"cannot read {src}: {exc}") from exc
    with inp:
        if inp.read(len(MAGIC)) != MAGIC:
            raise RecoverError(f"{src} is not an MCAP file (no MCAP magic at its start)")
        inp.seek(0)
        if _held(inp):
            raise RecoverError(f"{src} is being written by a live recorder: left alone")
        if not is_unfinished(src):  # finished meanwhile (checked again under the lock)
            raise RecoverError(f"{src} is complete: nothing to recover")
        size = os.fstat(inp.fileno()).st_size
        try:
            outf = open(tmp, "xb")  # noqa: SIM115 (closed below)
        except OSError as exc:
            raise RecoverError(f"cannot write {tmp}: {exc}") from exc
        try:
            with outf:
                _copy(inp, outf, size, report, dst.name)
                outf.flush()
                os.fsync(outf.fileno())
            os.replace(tmp, dst)
        except OSError as exc:
            raise RecoverError(f"cannot write the recovered {dst}: {exc}") from exc
        finally:
            tmp.unlink(missing_ok=True)
    return report


def _copy(inp: Any, outf: Any, size: int, report: RecoveryReport, name: str) -> None:
    writer: Writer | None = None
    schema_ids: dict[int, int] = {}  # old id -> new id
    schemas: dict[int, Schema] = {}
    channels: dict[int, tuple[int, Channel]] = {}  # old id -> (new id, record)
    counts: dict[int, int] = {}
    custom_data: dict[str, str] = {}  # the hexa record: the rosbag2 record's custom_data
    first_ns = last_ns = 0
    reader = StreamReader(inp, emit_chunks=True, validate_crcs=True)
    records = iter(reader.records)

    def start(profile: str = "ros2") -> Writer:
        w = Writer(outf, compression=CompressionType.ZSTD)
        w.start(profile=profile, library="hexa bag_recover")
        return w

    def take(rec: Any) -> None:
        nonlocal writer, first_ns, last_ns
        if isinstance(rec, Header):
            writer = writer or start(rec.profile)
            return
        writer = writer or start()
        if isinstance(rec, Schema):
            if rec.id not in schema_ids:
                schemas[rec.id] = rec
                schema_ids[rec.id] = writer.register_schema(rec.name, rec.encoding, rec.data)
        elif isinstance(rec, Channel):
            if rec.id not in channels and (rec.schema_id in schema_ids or rec.schema_id == 0):
                new = writer.register_channel(
                    rec.topic, rec.message_encoding, schema_ids.get(rec.schema_id, 0),
                    dict(rec.metadata),
                )  # fmt: skip
                channels[rec.id] = (new, rec)
                counts[rec.id] = 0
        elif isinstance(rec, Message):
            if rec.channel_id in channels:
                writer.add_message(
                    channels[rec.channel_id][0], rec.log_time, rec.data, rec.publish_time,
                    rec.sequence,
                )  # fmt: skip
                counts[rec.channel_id] += 1
                first_ns = rec.log_time if not first_ns else min(first_ns, rec.log_time)
                last_ns = max(last_ns, rec.log_time)
        elif isinstance(rec, Attachment):
            writer.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type, rec.data)
        elif isinstance(rec, Metadata) and rec.name != "rosbag2":
            writer.add_metadata(rec.name, dict(rec.metadata))
            if rec.name == "hexa":
                custom_data.update(rec.metadata)

    while True:
        try:
            rec = next(records)
            inner = breakup_chunk(rec, validate_crc=True) if isinstance(rec, Chunk) else [rec]
        except StopIteration:
            break
        except Exception as exc:  # noqa: BLE001 (any damaged record ends what can be read)
            report.stopped_by = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
            break
        for r in inner:
            take(r)
        report.bytes_read = inp.tell()
        if isinstance(rec, Footer):
            break
    if writer is None:
        writer = start()
    topics = []
    for old, (_new, ch) in channels.items():
        schema = schemas.get(ch.schema_id)
        try:
            qos = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "")) or []
        except yaml.YAMLError:
            qos = []
        topics.append((ch.topic, schema.name if schema else "", qos, counts[old]))
        report.topics[ch.topic] = report.topics.get(ch.topic, 0) + counts[old]
    report.messages = sum(counts.values())
    report.bytes_lost = max(0, size - report.bytes_read)
    writer.add_metadata(
        "rosbag2",
        {
            "serialization_format": "cdr",
            "serialized_metadata": rosbag2_metadata_yaml(
                name, topics, first_ns, last_ns, custom_data
            ),
        },
    )
    writer.finish()


def recover_unfinished(directory: str | Path, pattern: str = "*.mcap") -> list[RecoveryReport]:
    """:func:`recover` in place every unfinished file matching ``pattern`` in ``directory``
    that no live writer holds; one report per file recovered (a file that cannot be is left as
    it was)."""
    d = Path(directory)
    if not d.is_dir():
        return []
    reports = []
    for f in sorted(d.glob(pattern)):
        if f.is_file() and is_unfinished(f):
            try:
                reports.append(recover(f))
            except (RecoverError, OSError):
                continue  # held by a live writer, or unreadable: not ours to change
    return reports


def _targets(paths: Iterable[str]) -> list[Path]:
    out: list[Path] = []
    for p in map(Path, paths):
        out.extend(sorted(p.glob("*.mcap")) if p.is_dir() else [p])
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="recover", description="Rewrite unfinished MCAP bags (a killed recorder's) in place."
    )
    ap.add_argument("paths", nargs="+", help="MCAP files, or directories of them")
    ap.add_argument("--check", action="store_true", help="only list the unfinished files")
    args = ap.parse_args(argv)
    status = 0
    for f in _targets(args.paths):
        if not f.is_file():
            print(f"recover: {f}: no such file", file=sys.stderr)
            status = 1
        elif not is_unfinished(f):
            print(f"{f}: complete (or not MCAP): left as it is")
        elif args.check:
            print(f"{f}: unfinished")
        else:
            try:
                print(recover(f))
            except RecoverError as exc:
                print(f"recover: {exc}", file=sys.stderr)
                status = 1
    return status


if __name__ == "__main__":
    sys.exit(main())
