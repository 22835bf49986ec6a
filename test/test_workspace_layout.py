"""System checks of the colcon workspace layout: every package under src/ is well formed."""

import configparser
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.parent for p in (ROOT / "src").glob("*/package.xml"))
PYTHON_PACKAGES = [
    p
    for p in PACKAGES
    if ET.parse(p / "package.xml").findtext("export/build_type") == "ament_python"
]


def test_expected_packages_exist():
    names = {p.name for p in PACKAGES}
    assert {"hexa_msgs_py", "hexa_kinematics", "hexa_controller", "hexa_hil_bridge"} <= names


@pytest.mark.parametrize("pkg", PACKAGES, ids=lambda p: p.name)
def test_package_xml_format_3_and_name_matches_directory(pkg: Path):
    root = ET.parse(pkg / "package.xml").getroot()
    assert root.tag == "package"
    assert root.get("format") == "3"
    assert root.findtext("name") == pkg.name
    assert root.findtext("export/build_type") in {"ament_python", "ament_cmake"}


@pytest.mark.parametrize("pkg", PYTHON_PACKAGES, ids=lambda p: p.name)
def test_ament_python_package_has_script_dir_and_marker(pkg: Path):
    cfg = configparser.ConfigParser(interpolation=None)
    assert cfg.read(pkg / "setup.cfg"), f"{pkg.name}: setup.cfg missing"
    # ROS 2 (ros2 run / launch) looks for executables in lib/<pkg>, not bin/.
    assert cfg.get("develop", "script_dir") == f"$base/lib/{pkg.name}"
    assert cfg.get("install", "install_scripts") == f"$base/lib/{pkg.name}"
    assert (pkg / "resource" / pkg.name).is_file()
    assert (pkg / "setup.py").is_file()
    assert (pkg / pkg.name / "__init__.py").is_file()
