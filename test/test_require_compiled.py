"""HEXA_REQUIRE_COMPILED=1: a compiled path that is not built is an ImportError naming it, not a
silent fall-back to the Python reference (CI, ``.ci/run``, sets it: a broken build fails it).

Each case runs in a subprocess that hides one extension the way a missing build does (an import
finder that raises ModuleNotFoundError for it), then uses the code that would fall back.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

#: hides ``HIDDEN`` (a module name) as an unbuilt extension, then runs ``USE``
SCRIPT = """
import importlib.abc, sys
HIDDEN = {hidden!r}
class Missing(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == HIDDEN:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None
sys.meta_path.insert(0, Missing())
{use}
"""

#: (the extension, code that takes its compiled path, what that code returns without it)
CASES = {
    "hexa_kinematics._fastkin": (
        "import hexa_kinematics.native as n; print('compiled', n.COMPILED)",
        "compiled False",
    ),
    "hexa_hil_bridge._fastbridge": (
        "from hexa_hil_bridge.bridge_core import BridgeCore\n"
        "print('compiled', BridgeCore()._encode_commands is not None)",
        "compiled False",
    ),
    "hexa_controller._fastctl": (
        "from hexa_controller.supervisor import Controller\n"
        "print('compiled', Controller()._fast is not None)",
        "compiled False",
    ),
}


def run(hidden: str, use: str, require: str | None) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("HEXA_")}
    if require is not None:
        env["HEXA_REQUIRE_COMPILED"] = require
    return subprocess.run(
        [sys.executable, "-c", SCRIPT.format(hidden=hidden, use=use)],
        capture_output=True, text=True, timeout=120, env=env, cwd=REPO,
    )  # fmt: skip


@pytest.mark.parametrize("module", sorted(CASES))
def test_a_missing_extension_is_an_import_error_naming_it(module: str) -> None:
    use, _ = CASES[module]
    r = run(module, use, "1")
    assert r.returncode != 0, r.stdout + r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("ImportError: ") and module in last, r.stderr
    assert "HEXA_REQUIRE_COMPILED=1" in last, last


@pytest.mark.parametrize("require", [None, "0"])
@pytest.mark.parametrize("module", sorted(CASES))
def test_without_the_switch_the_reference_runs(module: str, require: str | None) -> None:
    use, fallback = CASES[module]
    r = run(module, use, require)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.strip() == fallback, r.stdout


@pytest.mark.parametrize("module", sorted(CASES))
def test_with_every_extension_built_the_switch_changes_nothing(module: str) -> None:
    use, _ = CASES[module]
    r = run("nothing.hidden", use, "1")
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.strip() == "compiled True", r.stdout


def test_a_missing_function_of_a_built_extension_is_named_too() -> None:
    use = (
        "import hexa_hil_bridge._fastbridge as f\n"
        "del f.encode_commands\n"
        "from hexa_hil_bridge.compiled import compiled\n"
        "compiled('encode_commands')"
    )
    r = run("nothing.hidden", use, "1")
    assert r.returncode != 0 and "hexa_hil_bridge._fastbridge.encode_commands" in r.stderr, (
        r.stderr
    )


def test_an_explicit_pure_switch_still_wins() -> None:
    """HEXA_*_PURE=1 asks for the references: not a fall-back, so not an error."""
    env = dict(os.environ, HEXA_REQUIRE_COMPILED="1", HEXA_KINEMATICS_PURE="1",
               HEXA_BRIDGE_PURE="1", HEXA_CONTROLLER_PURE="1")  # fmt: skip
    code = (
        "import hexa_kinematics.native as n\n"
        "from hexa_hil_bridge.bridge_core import BridgeCore\n"
        "from hexa_controller.supervisor import Controller\n"
        "print(n.COMPILED, BridgeCore()._encode_commands, Controller()._fast)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120, env=env)  # fmt: skip
    assert r.returncode == 0 and r.stdout.split() == ["False", "None", "None"], r.stdout + r.stderr


def test_a_pure_switch_asks_for_the_reference_so_a_missing_build_is_no_error() -> None:
    use, fallback = CASES["hexa_controller._fastctl"]
    pure = "import os; os.environ['HEXA_CONTROLLER_PURE'] = '1'\n"
    r = run("hexa_controller._fastctl", pure + use, "1")
    assert r.returncode == 0 and r.stdout.strip() == fallback, r.stdout + r.stderr


def test_make_test_requires_every_compiled_path() -> None:
    """`make test` exports the switch for all its steps, so a local run is CI's."""
    target = (REPO / "Makefile").read_text().split("\ntest:", 1)[1].split("\n\n", 1)[0]
    lines = [ln.strip() for ln in target.splitlines()]
    assert "export HEXA_REQUIRE_COMPILED=1" in lines, target
    first_pytest = next(i for i, ln in enumerate(lines) if "pytest " in ln and "#" not in ln)
    assert lines.index("export HEXA_REQUIRE_COMPILED=1") < first_pytest, target


def test_ci_requires_every_compiled_path() -> None:
    """CI (.ci/run, which runs `make test`) exports the switch for every step of the run."""
    lines = (REPO / ".ci" / "run").read_text().splitlines()
    assert "export HEXA_REQUIRE_COMPILED=1" in lines, lines
    assert lines.index("export HEXA_REQUIRE_COMPILED=1") < lines.index("make test"), lines
