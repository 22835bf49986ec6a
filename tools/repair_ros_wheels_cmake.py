#!/usr/bin/env python3
"""Repair the CMake configs installed by the PyPI ROS 2 wheels.

Why: the ros-jazzy-* wheels are built in a manylinux container, and the CMake config files they
install into the venv (``<venv>/share/**/*.cmake``) keep that build machine's absolute paths:

    /opt/python/cp3XX-cp3XX/include/python3.X                          (Python headers)
    /opt/python/cp3XX-cp3XX/lib/python3.X/site-packages/numpy/_core/include   (numpy headers)

Those paths do not exist here, so building an interface package (rosidl_generate_interfaces,
which compiles the Python C extension) fails. This script rewrites both prefixes to this
interpreter's real include dir (sysconfig) and ``numpy.get_include()``.

Idempotent: a second run finds nothing to change. Prints how many files/replacements it made.
Usage: python tools/repair_ros_wheels_cmake.py [PREFIX]   (PREFIX defaults to sys.prefix)
"""

from __future__ import annotations

import re
import sys
import sysconfig
from pathlib import Path

# Any cp3XX tag and python3.X version, not only the one we run with.
_NUMPY_RE = re.compile(
    r"/opt/python/cp3\d+-cp3\d+t?/lib/python3\.\d+t?/site-packages/numpy/_core/include"
)
_PYINC_RE = re.compile(r"/opt/python/cp3\d+-cp3\d+t?/include/python3\.\d+t?")


def repair_text(text: str, py_include: str, np_include: str) -> tuple[str, int]:
    """Return (new_text, number_of_replacements). numpy first: it is the longer match."""
    text, n_np = _NUMPY_RE.subn(lambda _m: np_include, text)
    text, n_py = _PYINC_RE.subn(lambda _m: py_include, text)
    return text, n_np + n_py


def main(argv: list[str]) -> int:
    prefix = Path(argv[1]) if len(argv) > 1 else Path(sys.prefix)
    try:
        import numpy
    except ImportError:
        print(
            "repair_ros_wheels_cmake: numpy is not installed in this interpreter", file=sys.stderr
        )
        return 1
    py_include = sysconfig.get_paths()["include"]
    np_include = numpy.get_include()
    share = prefix / "share"
    if not share.is_dir():
        print(f"repair_ros_wheels_cmake: {share} does not exist", file=sys.stderr)
        return 1

    scanned = changed = replacements = 0
    for path in sorted(share.rglob("*.cmake")):
        if not path.is_file():
            continue
        scanned += 1
        text = path.read_text(encoding="utf-8", errors="surrogateescape")
        new_text, n = repair_text(text, py_include, np_include)
        if n:
            path.write_text(new_text, encoding="utf-8", errors="surrogateescape")
            changed += 1
            replacements += n
    print(
        f"repair_ros_wheels_cmake: scanned {scanned} .cmake files under {share}, "
        f"changed {changed} files ({replacements} replacements); "
        f"python include={py_include}, numpy include={np_include}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
