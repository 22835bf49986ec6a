"""The layout the tree promises (docs/architecture.md): no import circle between the modules of
the shipped packages, and no benchmark inside them (they live in bench/ at the top).

An import inside a function counts: it hides a circle, it does not break it. Imports under
``if TYPE_CHECKING:`` do not (they never run).
"""

from __future__ import annotations

import ast
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _modules() -> dict[str, Path]:
    """Module name -> file, for every package src/<pkg>/<pkg>/ and its subpackages."""
    out = {}
    for top in sorted(REPO.glob("src/*")):
        root = top / top.name
        for f in sorted(root.rglob("*.py")) if (root / "__init__.py").is_file() else []:
            parts = (top.name, *f.relative_to(root).with_suffix("").parts)
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    return out


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The modules of ``known`` that module ``name`` imports anywhere in its code."""
    here = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    tree = ast.parse(path.read_text(), str(path))
    skipped = {
        id(node)
        for branch in ast.walk(tree)
        if isinstance(branch, ast.If) and "TYPE_CHECKING" in ast.unparse(branch.test)
        for stmt in branch.body
        for node in ast.walk(stmt)
    }
    found: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.ImportFrom):
            if node.level:  # relative: the package of the module, then up one per extra dot
                parent = ".".join(here[: len(here) - node.level + 1])
                base = f"{parent}.{node.module}" if node.module else parent
            else:
                base = node.module
            if base:
                found.add(base)
                found.update(f"{base}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    # a package importing its own submodules (its __init__) is not a circle; the name itself no
    # more than any parent package
    return {m for m in found if m in known and m != name and not name.startswith(m + ".")}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    state: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(u: str) -> None:
        state[u] = 1
        stack.append(u)
        for v in sorted(graph[u]):
            if state.get(v) == 1:
                found.append(stack[stack.index(v) :] + [v])
            elif v not in state:
                visit(v)
        stack.pop()
        state[u] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    return found


def test_the_cycle_finder_finds_a_hidden_circle(tmp_path: Path) -> None:
    (tmp_path / "a.py").write_text("from .b import x\n")
    (tmp_path / "b.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .c import y\n"
        "def f():\n    from .a import z  # a function-level import still closes the circle\n"
    )
    (tmp_path / "c.py").write_text("from .b import w\n")
    known = {"p.a", "p.b", "p.c"}
    graph = {m: _imports(m, tmp_path / f"{m[2:]}.py", known) for m in known}
    assert graph == {"p.a": {"p.b"}, "p.b": {"p.a"}, "p.c": {"p.b"}}
    assert _cycles(graph) == [["p.a", "p.b", "p.a"]]


def test_no_import_circle_in_the_packages() -> None:
    mods = _modules()
    assert len(mods) > 50, sorted(mods)  # the packages were found
    graph = {name: _imports(name, path, set(mods)) for name, path in mods.items()}
    assert _cycles(graph) == []


def test_no_benchmark_ships_in_a_package() -> None:
    shipped = sorted(str(f.relative_to(REPO)) for f in REPO.glob("src/*/*/bench*.py"))
    assert shipped == [], "benchmarks belong in bench/ at the top"
    assert (REPO / "bench" / "kinematics.py").is_file()


ROOTS = {
    "hexa_kinematics": "KinematicsError",
    "hexa_controller": "ControllerConfigError",
    "hexa_hil_bridge": "HilBridgeError",
    "hexa_recording": "RecordingError",
    "hexa_bringup": "BringupError",
}


def test_every_error_of_a_package_derives_from_its_root() -> None:
    bases: dict[str, dict[str, list[str]]] = {pkg: {} for pkg in ROOTS}
    for name, path in _modules().items():
        pkg = name.split(".")[0]
        if pkg not in ROOTS:
            continue
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ClassDef) and node.name.endswith("Error"):
                bases[pkg][node.name] = [ast.unparse(b).split(".")[-1] for b in node.bases]
    for pkg, root in ROOTS.items():
        assert root in bases[pkg], (pkg, sorted(bases[pkg]))

        def reaches(cls: str, seen: frozenset[str] = frozenset(), pkg: str = pkg) -> bool:
            if cls == ROOTS[pkg]:
                return True
            return any(b in bases[pkg] and b not in seen and reaches(b, seen | {cls})
                       for b in bases[pkg].get(cls, []))  # fmt: skip

        strays = sorted(c for c in bases[pkg] if not reaches(c))
        assert strays == [], f"{pkg}: errors outside {root}: {strays}"


#: the 600-line rule (docs/architecture.md): a file that grows past it does several jobs
MAX_LINES = 600


def test_no_source_file_over_600_lines() -> None:
    tracked = subprocess.run(
        ["git", "ls-files", "src"], cwd=REPO, capture_output=True, text=True, check=True
    ).stdout.split()
    assert len(tracked) > 100, tracked  # the tree was listed
    long = {
        name: n
        for name in tracked
        if name.endswith((".py", ".c", ".h"))
        and (n := len((REPO / name).read_text().splitlines())) > MAX_LINES
    }
    assert long == {}, f"files over {MAX_LINES} lines: split them along their jobs"


#: which packages each may import (docs/architecture.md, "Packages"): a layer never reaches up
LAYERS = {
    "hexa_runtime": set(),
    "hexa_kinematics": {"hexa_runtime", "hexa_msgs_py"},
    "hexa_controller": {"hexa_runtime", "hexa_msgs_py"},
    "hexa_recording": {"hexa_runtime", "hexa_kinematics", "hexa_msgs_py"},
    "hexa_hil_bridge": {"hexa_runtime", "hexa_kinematics", "hexa_recording", "hexa_msgs_py"},
    "hexa_bringup": {
        "hexa_runtime", "hexa_kinematics", "hexa_controller", "hexa_recording",
        "hexa_hil_bridge", "hexa_msgs_py",
    },
}  # fmt: skip


def test_packages_import_only_the_layers_below_them() -> None:
    mods = _modules()
    assert {m.split(".")[0] for m in mods} <= set(LAYERS), sorted(mods)
    for name, path in mods.items():
        pkg = name.split(".")[0]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                tops = {node.module.split(".")[0]}
            elif isinstance(node, ast.Import):
                tops = {a.name.split(".")[0] for a in node.names}
            else:
                continue
            for top in tops:
                if top.startswith("hexa_") and top != pkg:
                    assert top in LAYERS[pkg], (
                        f"{name} imports {top}: {pkg} may import {LAYERS[pkg]}"
                    )
