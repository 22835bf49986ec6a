"""Reading a hexa bag back: every message decoded, the run metadata, joint values in drive order.

What ``regress`` and the demo's analysis share. The reader is independent of the writer: the
``mcap`` library for the records and rosbags' typestore for the CDR, with each schema the bag
carries registered as it is met (so the suite's own messages decode too).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from hexa_runtime.joints import JOINT_NAMES

from .errors import RecordingError

#: metadata records of the recorder: ``parameters:<node name>`` (the node's parameters)
PARAMETERS_PREFIX = "parameters:"


class BagReadError(RecordingError, ValueError):
    """A bag that cannot be read back (the message names the file and the cause)."""


@dataclass(frozen=True)
class Record:
    """One message of a bag, decoded (``msg`` is a rosbags message object)."""

    topic: str
    log_ns: int
    msg: Any


@lru_cache(maxsize=1)
def typestore() -> Any:
    """rosbags' typestore of ROS 2 Jazzy (the suite's own types are registered from the bag)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def header_stamp(header: Any) -> float:
    """A std_msgs/Header's stamp in seconds."""
    return float(header.stamp.sec) + float(header.stamp.nanosec) * 1e-9


def joint_values(msg: Any, field: str) -> list[float] | None:
    """A JointState field (``position``, ``velocity``, ``effort``) in drive order (JOINT_NAMES);
    ``[]`` if the field is empty, None if the names are not the six drives."""
    values = list(getattr(msg, field))
    names = list(msg.name)
    if not values:
        return []
    if len(values) != len(names) or sorted(names) != sorted(JOINT_NAMES):
        return None
    by = dict(zip(names, values, strict=True))
    return [float(by[n]) for n in JOINT_NAMES]


def recorded_parameters(meta: dict[str, str], node: str) -> dict[str, Any]:
    """The parameters of ``node`` (e.g. ``/ik_service``) the bag's recorder read from it, as
    Python values; empty if it has none."""
    raw = meta.get(PARAMETERS_PREFIX + node)
    if raw is None:
        return {}
    return {k: json.loads(v) for k, v in json.loads(raw).items()}


def read_bag(path: Path) -> tuple[list[Record], dict[str, str]]:
    """Every message of the bag, decoded, in file order; and the ``hexa`` metadata record, plus
    each ``parameters:<node>`` record (the live nodes' parameters, written by the recorder) as
    one JSON string under that name. Raises :class:`BagReadError`."""
    from mcap.reader import make_reader
    from rosbags.typesys import get_types_from_msg

    ts = typestore()
    out: list[Record] = []
    meta: dict[str, str] = {}
    try:
        with path.open("rb") as fh:
            reader = make_reader(fh)
            for md in reader.iter_metadata():
                if md.name == "hexa":
                    meta = {**meta, **dict(md.metadata)}
                elif md.name.startswith(PARAMETERS_PREFIX):
                    meta[md.name] = json.dumps(dict(md.metadata))
        with path.open("rb") as fh:
            reader = make_reader(fh)
            registered: set[str] = set()
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                if schema is None:
                    continue
                name = schema.name
                if name not in ts.types and name not in registered:
                    root = schema.data.decode().split("\n" + "=" * 80 + "\n")[0]
                    ts.register(get_types_from_msg(root, name))
                    registered.add(name)
                out.append(
                    Record(channel.topic, message.log_time, ts.deserialize_cdr(message.data, name))
                )
    except (OSError, ValueError, KeyError) as exc:
        raise BagReadError(f"{path}: cannot read the bag: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - mcap raises its own types on corrupt files
        raise BagReadError(f"{path}: cannot read the bag: {type(exc).__name__}: {exc}") from None
    if not out:
        raise BagReadError(f"{path}: the bag has no messages")
    return out, meta
