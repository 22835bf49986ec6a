"""docs/interfaces.md against the code: parameters (name, type, default), topics, CLI options.

Every parameter of a node's schema (its ``PARAMETERS``, from which the node declares them all)
must be in that node's table with its ROS type and default, and the table must not list
parameters the node does not have; no node declares a parameter outside its schema.
Every ``"/hexa/..."`` name in the sources must be on the page (and the page may name no other),
every option of the suite's command-line programs must be on it, and the target_sim YAML table
must give the file's defaults. The helpers are tested on documents that are wrong, so that this
test can fail.
"""

from __future__ import annotations

import ast
import json
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import pytest
import yaml

from hexa_controller.params import PARAMETERS as CONTROLLER
from hexa_hil_bridge.hil_bridge_node import PARAMETERS as BRIDGE
from hexa_kinematics.ik_service_node import PARAMETERS as IK
from hexa_recording.recorder_node import PARAMETERS as RECORDER
from hexa_runtime.params import ros_type

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "interfaces.md"
SOURCES = sorted([*ROOT.glob("src/*/hexa_*/*.py"), *ROOT.glob("src/hexa_bringup/launch/*.py")])
NODE_SOURCES = {
    "ik_service": "src/hexa_kinematics/hexa_kinematics/ik_service_node.py",
    "controller": "src/hexa_controller/hexa_controller/controller_node.py",
    "hil_bridge": "src/hexa_hil_bridge/hexa_hil_bridge/hil_bridge_node.py",
    "recorder": "src/hexa_recording/hexa_recording/recorder_node.py",
}
HEXA_NAME = re.compile(r"""["'](/hexa/[A-Za-z0-9_/]+)["']""")
DOC_HEXA_NAME = re.compile(r"`(/hexa/[A-Za-z0-9_/]+)`")


# ---------------------------------------------------------------------- helpers
def _cells(line: str) -> list[str]:
    """Cells of a markdown table row (``\\|`` inside a cell is not a separator)."""
    return [c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]


def parameter_table(text: str, node: str) -> dict[str, tuple[str, str]]:
    """``name -> (type cell, default cell)`` of the first table under the heading
    ``### ... Parameters of `node```; LookupError if there is no such heading."""
    lines = text.splitlines()
    head = re.compile(rf"^#{{2,4}}\s.*Parameters of `{re.escape(node)}`\s*$")
    start = next((i for i, line in enumerate(lines) if head.match(line)), None)
    if start is None:
        raise LookupError(f"no heading 'Parameters of `{node}`'")
    rows: dict[str, tuple[str, str]] = {}
    in_table = False
    for line in lines[start + 1 :]:
        if line.startswith("#"):
            break
        if line.startswith("|"):
            in_table = True
            cells = _cells(line)
            m = re.fullmatch(r"`([^`]+)`", cells[0])
            if m and len(cells) >= 3:
                rows[m.group(1)] = (cells[1], cells[2])
        elif in_table:
            break
    return rows


def _same(a: Any, b: Any) -> bool:
    """Equal and of the same type (0 and 0.0 are different ROS parameter types)."""
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def parameter_problems(
    rows: Mapping[str, tuple[str, str]],
    declared: Mapping[str, Any],
    per_axis: frozenset[str] | set[str] = frozenset(),
) -> list[str]:
    """What is wrong with a parameter table (empty: nothing). ``per_axis``: parameters whose
    default is six equal doubles, documented as ``double, or double[6]`` with one value."""
    problems = [f"{n}: not documented" for n in declared if n not in rows]
    problems += [f"{n}: documented, but not declared" for n in rows if n not in declared]
    for name, default in declared.items():
        if name not in rows:
            continue
        type_cell, default_cell = rows[name]
        if name in per_axis:
            want_type, want = "double, or double[6]", default[0]
            if any(v != want for v in default):
                problems.append(f"{name}: the per-axis defaults differ: {default}")
        else:
            want_type, want = ros_type(default), default
        if type_cell != want_type:
            problems.append(f"{name}: type {type_cell!r}, declared {want_type!r}")
        m = re.fullmatch(r"`(.*)`", default_cell)
        try:
            documented = json.loads(m.group(1)) if m else None
        except json.JSONDecodeError:
            documented = None
        if m is None or not _same(documented, want):
            problems.append(f"{name}: default {default_cell}, declared {want!r}")
    return problems


def missing_names(text: str, names: set[str]) -> list[str]:
    """The names that the page never writes as `code`."""
    return sorted(n for n in names if f"`{n}`" not in text)


def declare_calls(path: Path) -> list[int]:
    """Lines of a source file that call ``declare_parameter(s)`` directly."""
    return [
        node.lineno
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, ast.Call)
        and isinstance(node.func, ast.Attribute)
        and node.func.attr in ("declare_parameter", "declare_parameters")
    ]


def help_options(main: Callable[[list[str]], Any], capsys: pytest.CaptureFixture[str]) -> set[str]:
    """The ``--options`` of a program, from its ``--help`` (argparse exits before anything)."""
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    return set(re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", text)) - {"--help"}


@pytest.fixture(scope="module")
def doc() -> str:
    return DOC.read_text()


# ---------------------------------------------------------------------- the helpers can fail
BAD_DOC = """
### 4.1 Parameters of `demo_node`

| name | type | default | unit | meaning |
|---|---|---|---|---|
| `rate` | double | `500` | Hz | an int where the node declares a double |
| `gone` | bool | `true` | – | the node has no such parameter |
| `gain` | double, or double[6] | `2.0` | – | |

Topics: `/hexa/goal_pose`.
"""


def test_the_helpers_find_what_is_wrong() -> None:
    rows = parameter_table(BAD_DOC, "demo_node")
    declared = {"rate": 500.0, "missing": "x", "gain": [1.0] * 6}
    problems = parameter_problems(rows, declared, per_axis={"gain"})
    assert "missing: not documented" in problems
    assert "gone: documented, but not declared" in problems
    assert any(p.startswith("rate: default") for p in problems), problems
    assert any(p.startswith("gain: default") for p in problems), problems
    assert missing_names(BAD_DOC, {"/hexa/goal_pose", "/hexa/nowhere"}) == ["/hexa/nowhere"]
    with pytest.raises(LookupError):
        parameter_table(BAD_DOC, "other_node")
    good = {"rate": ("double", "`500.0`"), "gone": ("bool", "`true`")}
    assert parameter_problems(good, {"rate": 500.0, "gone": True}) == []


# ---------------------------------------------------------------------- parameters
SCHEMAS = {"ik_service": IK, "controller": CONTROLLER, "hil_bridge": BRIDGE, "recorder": RECORDER}


@pytest.mark.parametrize("node", sorted(SCHEMAS))
def test_parameter_tables_match_the_schemas(doc: str, node: str) -> None:
    schema = SCHEMAS[node]
    declared = {name: p.default for name, p in schema.items()}
    per_axis = {n for n, p in schema.items() if p.dynamic and isinstance(p.default, list)}
    assert parameter_problems(parameter_table(doc, node), declared, per_axis) == []


@pytest.mark.parametrize("node", sorted(NODE_SOURCES))
def test_nodes_declare_only_through_their_schema(node: str) -> None:
    source = ROOT / NODE_SOURCES[node]
    assert "declare_parameters(self, PARAMETERS)" in source.read_text()
    assert declare_calls(source) == [], f"{source}: declare from the schema (hexa_runtime.params)"


def test_the_declaration_finder_finds_a_call(tmp_path: Path) -> None:
    f = tmp_path / "n.py"
    f.write_text("class N:\n    def __init__(self):\n        self.declare_parameter('x', 1)\n")
    assert declare_calls(f) == [3]


# ---------------------------------------------------------------------- topics and services
def test_every_hexa_name_in_the_sources_is_documented(doc: str) -> None:
    names = {m for path in SOURCES for m in HEXA_NAME.findall(path.read_text())}
    assert {"/hexa/drive_states", "/hexa/controller/requests"} <= names  # the scan works
    assert missing_names(doc, names) == []


def test_the_page_names_no_hexa_topic_the_code_does_not_have(doc: str) -> None:
    names = {m for path in SOURCES for m in HEXA_NAME.findall(path.read_text())}
    assert sorted(set(DOC_HEXA_NAME.findall(doc)) - names) == []


def test_topic_types_are_those_of_the_bags(doc: str) -> None:
    from hexa_bringup.lockstep import TOPIC_TYPES

    types: dict[str, str] = {}
    for line in doc.splitlines():
        cells = _cells(line) if line.startswith("| `/") else []
        if len(cells) >= 2:
            types.setdefault(cells[0].strip("`"), cells[1].strip("`"))  # the topics table
    for topic, type_name in TOPIC_TYPES.items():
        assert types.get(topic) == type_name, topic


# ---------------------------------------------------------------------- programs
def _mains() -> dict[str, Callable[[list[str]], Any]]:
    from hexa_bringup import all_in_one, demo, lockstep, regress
    from hexa_hil_bridge import bag_recover, can_tap, replay_node, target_sim

    return {
        "target_sim": target_sim.main,
        "can_tap": can_tap.main,
        "recover": bag_recover.main,
        "replay": replay_node.main,
        "all_in_one": all_in_one.main,
        "demo": demo.main,
        "regress": regress.main,
        "lockstep": lockstep.main,
    }


@pytest.mark.parametrize("program", sorted(_mains()))
def test_every_command_line_option_is_documented(
    doc: str, program: str, capsys: pytest.CaptureFixture[str]
) -> None:
    options = help_options(_mains()[program], capsys)
    assert options, f"{program}: no options found in --help"
    assert sorted(o for o in options if f"`{o}" not in doc) == []


def test_target_sim_yaml_table_gives_the_file_defaults(doc: str) -> None:
    data = yaml.safe_load((ROOT / "src/hexa_hil_bridge/config/target_sim.yaml").read_text())
    expected = {("top", k): v for k, v in data.items() if not isinstance(v, dict)}
    for section, values in data.items():
        if isinstance(values, dict):
            expected.update({(section, k): v for k, v in values.items()})
    rows: dict[tuple[str, str], Any] = {}
    for line in doc.splitlines():
        cells = _cells(line) if line.startswith("|") else []
        if len(cells) >= 3 and (cells[0] == "top" or cells[0].strip("`") in data):
            key = re.fullmatch(r"`([^`]+)`", cells[1])
            value = re.fullmatch(r"`([^`]+)`", cells[2])
            if key and value:
                rows[(cells[0].strip("`"), key.group(1))] = yaml.safe_load(value.group(1))
    assert sorted(set(expected) ^ set(rows)) == []
    wrong = [k for k, v in expected.items() if not _same(rows[k], v)]
    assert wrong == []
