"""Run metadata of a recording: the mechanism's geometry and the controller's gains (ROS-free).

Both the bridge's CAN recording and the standalone recorder put these into the ``hexa`` metadata
record of every file (:class:`hexa_recording.mcap_writer.McapBagWriter`'s ``run_metadata``), so a
bag says which mechanism and which gains produced it:

- ``geometry_file``, ``geometry_sha256``, ``geometry`` (the geometry as loaded and checked by
  :meth:`hexa_kinematics.Geometry.from_yaml`, in the YAML form of ``config/geometry.yaml``);
- ``controller_config_file``, ``controller_config_sha256``, ``controller_config`` (the file's text,
  comments included: the controller's parameter file, gains and limits).

The defaults are the installed package files (``share/hexa_kinematics/config/geometry.yaml`` and
``share/hexa_controller/config/controller.yaml``). These are the files the nodes are *meant* to run
with. A recorder cannot see parameters given to the controller on its command line.

Metadata never stops a recording. When a file is missing or invalid, the error goes into
``geometry_error`` or ``controller_config_error``, and the caller gets it back as a warning to log.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import yaml

from hexa_kinematics.geometry import Geometry, default_geometry_path

__all__ = ["default_controller_config_path", "mechanism_metadata"]


def default_controller_config_path() -> Path | None:
    """The installed ``hexa_controller/config/controller.yaml``, or the source tree's, or None."""
    candidates: list[Path] = []
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(
            Path(get_package_share_directory("hexa_controller")) / "config" / "controller.yaml"
        )
    except Exception:  # noqa: BLE001 - no ament index, or hexa_controller not installed
        pass
    # A source checkout: src/hexa_recording/hexa_recording/ -> src/hexa_controller/config/.
    here = Path(__file__).resolve().parent
    candidates.append(here.parents[1] / "hexa_controller" / "config" / "controller.yaml")
    for c in candidates:
        if c.is_file():
            return c
    return None


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def mechanism_metadata(
    geometry_file: str | Path = "", controller_config: str | Path = ""
) -> tuple[dict[str, str], list[str]]:
    """``(metadata, warnings)`` for the geometry and controller files (empty: the defaults)."""
    meta: dict[str, str] = {}
    warnings: list[str] = []

    gpath = Path(geometry_file) if str(geometry_file) else default_geometry_path()
    meta["geometry_file"] = str(gpath)
    try:
        raw = gpath.read_bytes()
        geometry = Geometry.from_yaml(gpath)  # checked: the geometry the IK node would use
    except (OSError, ValueError) as exc:  # GeometryError is a ValueError
        meta["geometry_error"] = f"geometry not recorded: {exc}"
        warnings.append(meta["geometry_error"])
    else:
        meta["geometry_sha256"] = _sha256(raw)
        meta["geometry"] = yaml.safe_dump(geometry.to_mapping(), sort_keys=False)

    cpath = Path(controller_config) if str(controller_config) else default_controller_config_path()
    if cpath is None:
        meta["controller_config_file"] = ""
        meta["controller_config_error"] = (
            "controller gains not recorded: hexa_controller's config/controller.yaml not found "
            "(set the controller_config parameter)"
        )
        warnings.append(meta["controller_config_error"])
        return meta, warnings
    meta["controller_config_file"] = str(cpath)
    try:
        raw = cpath.read_bytes()
        text = raw.decode("utf-8")
        yaml.safe_load(text)  # at least valid YAML; the controller checks the keys itself
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        meta["controller_config_error"] = f"controller gains not recorded: {cpath}: {exc}"
        warnings.append(meta["controller_config_error"])
    else:
        meta["controller_config_sha256"] = _sha256(raw)
        meta["controller_config"] = text
    return meta, warnings
