"""Package checks for hexa_controller: consistent metadata, and the built package is installed."""

import ast
import xml.etree.ElementTree as ET
from pathlib import Path

from ament_index_python.packages import get_package_share_directory, get_resource

import hexa_controller

PKG = "hexa_controller"
PKG_DIR = Path(__file__).resolve().parents[1]


def _package_xml() -> ET.Element:
    return ET.parse(PKG_DIR / "package.xml").getroot()


def _setup_name_and_version() -> tuple[str, str]:
    """Read package_name and version= from setup.py without running it."""
    tree = ast.parse((PKG_DIR / "setup.py").read_text())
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


def test_package_xml_is_format_3_ament_python():
    root = _package_xml()
    assert root.get("format") == "3"
    assert root.findtext("name") == PKG
    assert root.findtext("export/build_type") == "ament_python"


def test_names_and_versions_match():
    name, version = _setup_name_and_version()
    assert name == PKG
    assert (PKG_DIR / "resource" / PKG).is_file()
    assert Path(hexa_controller.__file__).parent.name == PKG
    assert version == _package_xml().findtext("version") == hexa_controller.__version__


def test_installed_share_and_resource_marker():
    share = Path(get_package_share_directory(PKG))
    assert (share / "package.xml").is_file()
    assert (share / "config" / "controller.yaml").is_file()  # the parameter file of `controller`
    content, prefix = get_resource("packages", PKG)
    assert Path(prefix, "share", PKG) == share
