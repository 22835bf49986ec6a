"""Loading the suite's YAML configuration files: the two checks every loader makes.

Each package keeps its own error class; these helpers raise the class they are given, with the
message prefixed by the section (``plant: unknown keys ...``) or by the file path.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any


def check_mapping(
    data: Any,
    known: Iterable[str],
    error: type[Exception],
    *,
    section: str | None = None,
    what: str | None = None,
) -> Mapping[str, Any]:
    """``data`` as a mapping whose keys are all in ``known`` (unknown keys are typos).

    ``section`` prefixes both messages (``"plant: ..."``); ``what`` names the value in the
    "must be a mapping" message (default: the section).
    """
    prefix = f"{section}: " if section else ""
    if not isinstance(data, Mapping):
        raise error(f"{what or section}: must be a mapping, got {type(data).__name__}")
    keys = list(known)
    unknown = sorted(set(data) - set(keys))
    if unknown:
        shown = keys if not isinstance(known, (set, frozenset)) else sorted(keys)
        raise error(f"{prefix}unknown keys {unknown}; known: {shown}")
    return data


def read_yaml(path: str | Path, error: type[Exception]) -> Any:
    """Parse a YAML file; unreadable or invalid files raise ``error`` naming the file."""
    import yaml

    path = Path(path)
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise error(f"{path}: not valid YAML: {exc}") from None


def package_config_path(package: str, name: str, source_config_dir: Path) -> Path:
    """``config/<name>`` of a ROS package: its installed share/ copy when the ament index has
    the package, else the source tree's ``source_config_dir / name``."""
    candidates = [source_config_dir / name]
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.insert(0, Path(get_package_share_directory(package)) / "config" / name)
    except Exception:  # noqa: BLE001 - no ament index outside a ROS workspace
        pass
    for c in candidates:
        if c.is_file():
            return c
    return candidates[-1]
