"""The ``live`` mark (conftest.py at the top, docs/testing.md) names tests that exist, and every
test that runs a ROS session of processes (test/helpers/rosproc.py) carries it."""

from __future__ import annotations

import ast
import importlib.util
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _marks() -> tuple[set[str], set[tuple[str, str]]]:
    spec = importlib.util.spec_from_file_location("hexa_root_conftest", ROOT / "conftest.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.LIVE_FILES, module.LIVE_TESTS


def _test_functions(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    funcs = (n for n in tree.body if isinstance(n, ast.FunctionDef))
    return {n.name for n in funcs if n.name.startswith("test_")}


def _imports_rosproc(rel: str) -> bool:
    """``from rosproc import ...`` anywhere in the file (in a function too)."""
    tree = ast.parse((ROOT / rel).read_text())
    return any(isinstance(n, ast.ImportFrom) and n.module == "rosproc" for n in ast.walk(tree))


def test_every_live_entry_names_a_test_that_exists() -> None:
    files, tests = _marks()
    for rel in files:
        assert _test_functions(ROOT / rel), f"{rel}: no tests there"
    for rel, name in tests:
        assert rel not in files, f"{rel} is live as a whole already"
        assert name in _test_functions(ROOT / rel), f"{rel} has no {name}"


def test_every_test_of_a_ros_session_is_live() -> None:
    files, tests = _marks()
    listed = subprocess.run(["git", "ls-files", "test", "src"], cwd=ROOT, capture_output=True,
                            text=True, check=True).stdout.split()  # fmt: skip
    sessions = {
        rel
        for rel in listed
        if Path(rel).name.startswith("test_") and rel.endswith(".py") and _imports_rosproc(rel)
    }
    assert sessions, "no test file uses rosproc: the check checks nothing"
    for rel in sorted(sessions - files):  # a file of both kinds: each session's test is listed
        source = (ROOT / rel).read_text()
        tree = ast.parse(source)
        for node in tree.body:
            if isinstance(node, ast.FunctionDef) and node.name.startswith("test_"):
                if any(isinstance(c, ast.Call) and getattr(c.func, "id", "") == "session"
                       for c in ast.walk(node)):  # fmt: skip
                    assert (rel, node.name) in tests, f"{rel}::{node.name} runs a session"


def test_the_marker_selects_them() -> None:
    """``-m live`` and ``-m "not live"`` split the suite (a few files, collected only)."""
    files = ["test/test_hil_bridge_dds.py", "test/test_host_cycle.py",
             "src/hexa_hil_bridge/test/test_bridge_lockstep.py",
             "src/hexa_runtime/test/test_deadline.py"]  # fmt: skip
    counts = {}
    for expr in ("live", "not live"):
        r = subprocess.run(
            [sys.executable, "-m", "pytest", "--co", "-q", "-m", expr, "-p", "no:cacheprovider",
             *files],
            cwd=ROOT, capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
        counts[expr] = r.stdout
    live = counts["live"]
    assert "test/test_hil_bridge_dds.py::" in live and "test_host_cycle.py::test_all_in_one" in live
    assert "test_bridge_lockstep.py" not in live and "test_deadline.py" not in live
    fast = counts["not live"]
    assert "test_bridge_lockstep.py::" in fast and "test/test_hil_bridge_dds.py" not in fast
    assert "test_host_cycle.py::test_one_cycle" in fast and "test_all_in_one" not in fast
