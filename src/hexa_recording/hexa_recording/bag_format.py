"""What a rosbag2 MCAP holds besides its messages, shared by the writer and the recovery:
the rosbag2 metadata record, and the error of recording."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import yaml

from .errors import RecordingError

__all__ = ["RecorderError", "rosbag2_metadata_yaml"]


class RecorderError(RecordingError):
    """Recording failed (unwritable path, full disk, missing message definition, ...).

    Raised once; the writer has then stopped and drops everything given to it afterwards.
    """


def rosbag2_metadata_yaml(
    file_name: str,
    topics: Sequence[tuple[str, str, list[dict[str, Any]], int]],
    first_ns: int,
    last_ns: int,
    custom_data: Mapping[str, str],
) -> str:
    """The ``serialized_metadata`` of a file's ``rosbag2`` record (rosbag2 metadata v9), for
    ``topics`` given as (name, ``pkg/msg/Type``, offered QoS profiles, message count)."""
    count = sum(t[3] for t in topics)
    duration = max(0, last_ns - first_ns)
    info = {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": first_ns},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": name,
                    "type": type_name,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": qos,
                    "type_description_hash": "",
                },
                "message_count": n,
            }
            for name, type_name, qos, n in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [
            {
                "path": file_name,
                "starting_time": {"nanoseconds_since_epoch": first_ns},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }
        ],
        "custom_data": dict(custom_data),
        "ros_distro": "jazzy",
    }
    return yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)
