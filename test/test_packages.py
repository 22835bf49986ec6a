"""Every ament_python package of src/: consistent metadata, and the built package is installed.

One test for all of them (each package carried a copy of these checks before)."""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory, get_resource

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGES = sorted(
    p.parent.name
    for p in SRC.glob("*/package.xml")
    if ET.parse(p).getroot().findtext("export/build_type") == "ament_python"
)


def _setup_name_and_version(pkg: str) -> tuple[str, str]:
    """package_name and version= from setup.py, read without running it."""
    tree = ast.parse((SRC / pkg / "setup.py").read_text())
    consts = {
        t.id: n.value.value
        for n in tree.body
        if isinstance(n, ast.Assign) and isinstance(n.value, ast.Constant)
        for t in n.targets
        if isinstance(t, ast.Name)
    }
    version = next(
        kw.value.value
        for n in ast.walk(tree)
        if isinstance(n, ast.Call)
        for kw in n.keywords
        if kw.arg == "version" and isinstance(kw.value, ast.Constant)
    )
    return consts["package_name"], version


def test_the_packages_are_found() -> None:
    assert {"hexa_runtime", "hexa_kinematics", "hexa_controller", "hexa_hil_bridge",
            "hexa_recording", "hexa_bringup"} == set(PACKAGES)  # fmt: skip


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_is_format_3_ament_python(pkg: str) -> None:
    root = ET.parse(SRC / pkg / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == pkg
    assert root.findtext("export/build_type") == "ament_python"


@pytest.mark.parametrize("pkg", PACKAGES)
def test_names_and_versions_match(pkg: str) -> None:
    name, version = _setup_name_and_version(pkg)
    module = importlib.import_module(pkg)
    assert name == pkg
    assert (SRC / pkg / "resource" / pkg).is_file()
    assert Path(module.__file__ or "").parent.name == pkg
    xml_version = ET.parse(SRC / pkg / "package.xml").getroot().findtext("version")
    assert version == xml_version == module.__version__


@pytest.mark.parametrize("pkg", PACKAGES)
def test_installed_share_config_and_resource_marker(pkg: str) -> None:
    share = Path(get_package_share_directory(pkg))
    assert (share / "package.xml").is_file()
    for config in sorted((SRC / pkg / "config").glob("*.yaml")):
        assert (share / "config" / config.name).is_file(), config  # parameter files installed
    _content, prefix = get_resource("packages", pkg)
    assert Path(prefix, "share", pkg) == share


def test_the_old_module_names_are_the_same_programs() -> None:
    from hexa_hil_bridge import bag_recover as old_recover
    from hexa_hil_bridge import recorder_node as old_recorder
    from hexa_hil_bridge import replay_node as old_replay
    from hexa_recording import bag_recover, recorder_node, replay_node

    assert old_recorder.main is recorder_node.main
    assert old_recorder.PARAMETERS is recorder_node.PARAMETERS
    assert old_replay.main is replay_node.main
    assert old_recover.main is bag_recover.main


def test_the_old_module_name_runs_as_a_program(tmp_path: Path) -> None:
    # recover on an empty folder: nothing to do, exit 0, through the old -m name
    out = subprocess.run(
        [sys.executable, "-m", "hexa_hil_bridge.bag_recover", str(tmp_path)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert out.returncode == 0, out.stdout + out.stderr
