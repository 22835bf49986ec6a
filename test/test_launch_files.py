"""The launch files of hexa_bringup parse and name only executables, parameters, files that exist.

``launch``/``launch_ros`` are not installable here (docs/architecture.md §3), so each launch file is
imported with small stand-ins for ``launch``, ``launch.actions``, ``launch.conditions``,
``launch.launch_description_sources``, ``launch.substitutions``, ``launch_ros.actions``,
``launch_ros.substitutions``, ``launch_ros.parameter_descriptions`` and ``ament_index_python``
(installed into ``sys.modules`` only while the file loads). They keep the real signatures (an
unknown keyword is a TypeError, as in launch) and record every action. The checker then finds:

- (package, executable) that is no console script of that package's setup.py, or whose
  ``module:function`` does not exist in the source tree;
- a ROS node started with ExecuteProcess, or a plain program (target_sim) started with Node
  (Node always appends ``--ros-args``, which argparse rejects); options a program's argparse
  parser rejects;
- parameter names (inline dicts and parameter files) the node does not declare, read from the
  node's parameter schema (its module's ``PARAMETERS``, which the node declares from); inline
  values of another type than the declared default;
- parameter files without a section for the node, paths under a package's share directory that
  setup.py does not install from an existing source file;
- LaunchConfigurations that are not declared, include arguments the included file does not
  declare, actions created but not returned.

The negative tests run the checker on temporary copies with one deliberate mistake each.
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import functools
import importlib
import importlib.util
import io
import os
import runpy
import sys
import types
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
LAUNCH_DIR = SRC / "hexa_bringup" / "launch"
LAUNCH_FILES = sorted(LAUNCH_DIR.glob("*.launch.py"))
#: What the get_package_share_directory stand-in returns: <SHARE>/<package>.
SHARE = "/hexa-launch-test/share"


class LaunchCheckError(AssertionError):
    """A launch file names something that does not exist; the message lists every problem."""


# --------------------------------------------------------------------------- packages (setup.py)


def ros_packages() -> list[str]:
    return sorted(p.parent.name for p in SRC.glob("*/package.xml"))


@functools.cache
def setup_kwargs(package: str) -> dict[str, Any]:
    """The keyword arguments src/<package>/setup.py passes to setup() (run with a fake setuptools,
    in the package's directory so that its globs see the files colcon would install)."""
    setup_py = SRC / package / "setup.py"
    if not setup_py.is_file():
        raise LaunchCheckError(f"package {package!r} has no setup.py under src/")
    captured: dict[str, Any] = {}
    fake = types.ModuleType("setuptools")
    fake.setup = lambda **kw: captured.update(kw)  # type: ignore[attr-defined]
    fake.find_packages = lambda *a, **kw: []  # type: ignore[attr-defined]
    fake.Extension = lambda *a, **kw: None  # type: ignore[attr-defined]
    saved, cwd = sys.modules.get("setuptools"), os.getcwd()
    sys.modules["setuptools"] = fake
    try:
        os.chdir(setup_py.parent)
        runpy.run_path(str(setup_py))
    finally:
        os.chdir(cwd)
        if saved is None:
            sys.modules.pop("setuptools", None)
        else:
            sys.modules["setuptools"] = saved
    return captured


def console_scripts(package: str) -> dict[str, str]:
    """``{executable: "module:function"}`` of a package's console scripts."""
    entries = setup_kwargs(package).get("entry_points", {}).get("console_scripts", [])
    out = {}
    for entry in entries:
        name, _, target = entry.partition("=")
        out[name.strip()] = target.strip()
    return out


def installed_files(package: str) -> dict[str, Path]:
    """``{"share/<package>/...": source file}`` for every data file setup.py installs."""
    out = {}
    for dest, files in setup_kwargs(package).get("data_files", []):
        for f in files:
            out[f"{dest}/{Path(f).name}"] = SRC / package / f
    return out


def share_source(path: str, prefix: str = SHARE) -> Path:
    """The source file installed at ``<prefix>/<package>/<rest>`` (``prefix`` = what
    get_package_share_directory's parent is); raises if setup.py installs no such file."""
    rel = os.path.relpath(os.path.normpath(path), prefix)
    package = rel.split(os.sep)[0]
    if rel.startswith("..") or package not in ros_packages():
        raise LaunchCheckError(f"{path}: not under the share directory of a package in src/")
    source = installed_files(package).get(f"share/{rel}")
    if source is None:
        raise LaunchCheckError(f"{path}: setup.py of {package} installs no share/{rel}")
    if not source.is_file():
        raise LaunchCheckError(f"{path}: installed from {source}, which does not exist")
    return source


def entry_point(package: str, executable: str) -> tuple[str, str]:
    """``(module, function)`` of a console script, checked to exist in the source tree."""
    scripts = console_scripts(package)
    if executable not in scripts:
        raise LaunchCheckError(
            f"{package} has no console script {executable!r} (setup.py has: {sorted(scripts)})"
        )
    module, _, function = scripts[executable].partition(":")
    source = module_source(module)
    tree = ast.parse(source.read_text())
    if not any(isinstance(n, ast.FunctionDef) and n.name == function for n in tree.body):
        raise LaunchCheckError(f"{package} {executable}: {source} defines no {function}()")
    return module, function


def module_source(module: str) -> Path:
    """src/<package>/<package>/.../<name>.py of an importable module of the workspace."""
    parts = module.split(".")
    path = SRC / parts[0] / Path(*parts).with_suffix(".py")
    if not path.is_file():
        raise LaunchCheckError(f"module {module} has no source file {path.relative_to(ROOT)}")
    return path


# --------------------------------------------------------------------------- nodes (their source)


@dataclass
class NodeInfo:
    name: str  #: the node name the code gives (super().__init__("name"))
    parameters: dict[str, Any]  #: declared name -> default (None if not a literal)


def _node_classes(tree: ast.Module) -> list[ast.ClassDef]:
    """The module's classes derived from rclpy's Node or LifecycleNode."""
    return [
        c
        for c in tree.body
        if isinstance(c, ast.ClassDef)
        and any(isinstance(b, ast.Name) and b.id in ("Node", "LifecycleNode") for b in c.bases)
    ]


@functools.cache
def node_info(module_name: str) -> NodeInfo:
    """Node name (from the source: ``super().__init__("name")`` of its one rclpy Node class)
    and parameters (its schema: the module's ``PARAMETERS``, from which the node declares
    every parameter; test_docs_interfaces checks that it declares no other)."""
    path = module_source(module_name)
    tree = ast.parse(path.read_text())
    classes = _node_classes(tree)
    if len(classes) != 1:
        names = [c.name for c in classes]
        raise LaunchCheckError(f"{module_name}: expected one rclpy Node class, found {names}")
    name = None
    for call in ast.walk(classes[0]):
        if (
            isinstance(call, ast.Call)
            and isinstance(call.func, ast.Attribute)
            and call.func.attr == "__init__"
            and isinstance(call.func.value, ast.Call)
            and call.args
            and isinstance(call.args[0], ast.Constant)
            and isinstance(call.args[0].value, str)
        ):
            name = call.args[0].value
    if name is None:
        raise LaunchCheckError(f"{module_name}: no node name in super().__init__(...)")
    schema = getattr(importlib.import_module(module_name), "PARAMETERS", None)
    if not isinstance(schema, Mapping):
        raise LaunchCheckError(f"{module_name}: no PARAMETERS schema")
    return NodeInfo(name, {n: p.default for n, p in schema.items()})


def yaml_sections(path: Path, node: str) -> list[dict[str, Any]]:
    """The ``ros__parameters`` of a parameter file that apply to a node named ``node``."""
    data = yaml.safe_load(path.read_text()) or {}
    return [
        dict(data[key].get("ros__parameters") or {})
        for key in (node, f"/{node}", "/**")
        if isinstance(data.get(key), dict) and "ros__parameters" in data[key]
    ]


# --------------------------------------------------------------------------- the stand-ins


class _Load:
    """What one launch file created while it was loaded."""

    def __init__(self) -> None:
        self.actions: list[Any] = []
        self.configurations: list[str] = []


_CURRENT: list[_Load] = []


def _record(obj: Any) -> None:
    _CURRENT[-1].actions.append(obj)


_PROCESS_KWARGS = {
    "name", "cwd", "env", "additional_env", "shell", "sigterm_timeout", "sigkill_timeout",
    "emulate_tty", "output", "output_format", "cached_output", "log_cmd", "on_exit", "respawn",
    "respawn_delay", "respawn_max_retries", "prefix", "condition",
}  # fmt: skip


def _process_kwargs(kind: str, kwargs: dict[str, Any]) -> None:
    unknown = set(kwargs) - _PROCESS_KWARGS
    if unknown:
        raise TypeError(f"{kind}() got unexpected keyword arguments {sorted(unknown)}")


class LaunchDescription:
    def __init__(self, initial_entities: list[Any] | None = None) -> None:
        self.entities = list(initial_entities or [])


class DeclareLaunchArgument:
    def __init__(
        self,
        name: str,
        *,
        default_value: Any = None,
        description: str | None = None,
        choices: list[str] | None = None,
        **kwargs: Any,
    ) -> None:
        if kwargs:
            raise TypeError(f"DeclareLaunchArgument() got unexpected {sorted(kwargs)}")
        self.name, self.default_value, self.description = name, default_value, description
        self.choices = choices
        _record(self)


class ExecuteProcess:
    def __init__(self, *, cmd: list[Any], **kwargs: Any) -> None:
        _process_kwargs("ExecuteProcess", kwargs)
        self.cmd, self.kwargs = list(cmd), kwargs
        _record(self)


class IncludeLaunchDescription:
    def __init__(
        self,
        launch_description_source: Any,
        *,
        launch_arguments: Any = None,
        condition: Any = None,
    ) -> None:
        self.source = launch_description_source
        self.launch_arguments = list(launch_arguments or [])
        self.condition = condition
        _record(self)


class PythonLaunchDescriptionSource:
    def __init__(self, launch_file_path: Any) -> None:
        self.path = launch_file_path


class IfCondition:
    def __init__(self, predicate_expression: Any) -> None:
        self.predicate = predicate_expression


class UnlessCondition(IfCondition):
    pass


class LaunchConfiguration:
    def __init__(self, variable_name: str, *, default: Any = None) -> None:
        self.name, self.default = variable_name, default
        _CURRENT[-1].configurations.append(variable_name)


class Node:
    def __init__(
        self,
        *,
        executable: str,
        package: str | None = None,
        name: str | None = None,
        namespace: str | None = None,
        exec_name: str | None = None,
        parameters: list[Any] | None = None,
        remappings: list[Any] | None = None,
        ros_arguments: list[Any] | None = None,
        arguments: list[Any] | None = None,
        **kwargs: Any,
    ) -> None:
        _process_kwargs("Node", kwargs)
        self.executable, self.package, self.name = executable, package, name
        self.parameters = list(parameters or [])
        self.arguments = list(arguments or []) + list(ros_arguments or [])
        self.remappings = list(remappings or [])
        self.kwargs = kwargs
        _record(self)


class ExecutableInPackage:
    def __init__(self, executable: str, package: str) -> None:
        self.executable, self.package = executable, package


class ParameterValue:
    def __init__(self, value: Any, *, value_type: Any = None) -> None:
        self.value, self.value_type = value, value_type


def get_package_share_directory(package_name: str) -> str:
    if package_name not in ros_packages():
        raise LookupError(f"package {package_name!r} not found (no src/{package_name}/package.xml)")
    return f"{SHARE}/{package_name}"


def _stand_in_modules() -> dict[str, types.ModuleType]:
    contents = {
        "launch": {"LaunchDescription": LaunchDescription},
        "launch.actions": {
            "DeclareLaunchArgument": DeclareLaunchArgument,
            "ExecuteProcess": ExecuteProcess,
            "IncludeLaunchDescription": IncludeLaunchDescription,
        },
        "launch.conditions": {"IfCondition": IfCondition, "UnlessCondition": UnlessCondition},
        "launch.launch_description_sources": {
            "PythonLaunchDescriptionSource": PythonLaunchDescriptionSource
        },
        "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
        "launch_ros": {},
        "launch_ros.actions": {"Node": Node},
        "launch_ros.substitutions": {"ExecutableInPackage": ExecutableInPackage},
        "launch_ros.parameter_descriptions": {"ParameterValue": ParameterValue},
        "ament_index_python": {"get_package_share_directory": get_package_share_directory},
        "ament_index_python.packages": {"get_package_share_directory": get_package_share_directory},
    }
    modules = {}
    for name, attrs in contents.items():
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        modules[name] = module
    for name, module in modules.items():  # submodules as attributes of their parents
        parent, _, child = name.rpartition(".")
        if parent:
            setattr(modules[parent], child, module)
    return modules


@contextlib.contextmanager
def stand_ins() -> Iterator[None]:
    """The stand-in modules in sys.modules (the real ones, if any, come back afterwards)."""
    with pytest.MonkeyPatch.context() as mp:
        for name, module in _stand_in_modules().items():
            mp.setitem(sys.modules, name, module)
        yield


# --------------------------------------------------------------------------- the checker


@dataclass
class Launch:
    """A checked launch file."""

    path: Path
    arguments: dict[str, Any]  #: declared here: name -> default
    nodes: list[Node] = field(default_factory=list)
    processes: list[ExecuteProcess] = field(default_factory=list)
    includes: list[tuple[Launch, dict[str, Any]]] = field(default_factory=list)

    def all_arguments(self) -> dict[str, Any]:
        """Declared here or in an included file (what ``ros2 launch ... name:=value`` may set)."""
        out: dict[str, Any] = {}
        for included, _ in self.includes:
            out.update(included.all_arguments())
        out.update(self.arguments)
        return out

    def all_nodes(self) -> list[Node]:
        return self.nodes + [n for inc, _ in self.includes for n in inc.all_nodes()]


def load(path: Path) -> tuple[LaunchDescription, _Load]:
    """Import a launch file with the stand-ins and call generate_launch_description()."""
    name = "launch_under_test_" + path.name.replace(".", "_")
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    state = _Load()
    _CURRENT.append(state)
    try:
        with stand_ins():
            spec.loader.exec_module(module)
            generate = getattr(module, "generate_launch_description", None)
            if generate is None:
                raise LaunchCheckError(f"{path.name}: no generate_launch_description()")
            description = generate()
    finally:
        _CURRENT.pop()
    if not isinstance(description, LaunchDescription):
        raise LaunchCheckError(f"{path.name}: generate_launch_description() returned {description}")
    return description, state


class _Checker:
    def __init__(self, path: Path, arguments: dict[str, Any]) -> None:
        self.path, self.arguments = path, arguments
        self.problems: list[str] = []

    def problem(self, text: str) -> None:
        self.problems.append(f"{self.path.name}: {text}")

    def resolve(self, value: Any) -> Any:
        """A value with the launch arguments' defaults substituted (strings stay strings)."""
        if isinstance(value, LaunchConfiguration):
            if value.name not in self.arguments:
                return value.default  # reported as undeclared already
            return self.arguments[value.name]
        if isinstance(value, ParameterValue):
            return self.resolve(value.value)
        if isinstance(value, os.PathLike):
            return os.fspath(value)
        if isinstance(value, (list, tuple)) and all(
            isinstance(v, (str, LaunchConfiguration)) for v in value
        ):
            return "".join(str(self.resolve(v)) for v in value)
        return value

    def share_file(self, value: Any, what: str) -> Path | None:
        path = self.resolve(value)
        if not isinstance(path, str):
            self.problem(f"{what}: {path!r} is not a path")
            return None
        try:
            return share_source(path)
        except LaunchCheckError as exc:
            self.problem(f"{what}: {exc}")
            return None

    def check_condition(self, condition: Any, what: str) -> None:
        if condition is None:
            return
        value = self.resolve(condition.predicate)
        if str(value).lower() not in ("true", "false", "1", "0"):
            self.problem(f"{what}: condition {value!r} is not true/false")

    def check_value_type(self, node: str, name: str, value: Any, declared: Any) -> None:
        if declared is None:
            return
        expected = type(declared)
        if isinstance(value, ParameterValue):
            got = value.value_type
            text = self.resolve(value.value)
            if got is not None and got is not str and isinstance(text, str):
                parsed = yaml.safe_load(text)
                if type(parsed) is not got:
                    self.problem(f"{node}: {name}: default {text!r} is no {got.__name__}")
        elif isinstance(value, LaunchConfiguration):
            got = type(yaml.safe_load(str(self.resolve(value))))
        else:
            got = type(value)
        if got is not expected:
            name_of = getattr(got, "__name__", got)
            self.problem(
                f"{node}: parameter {name} gets a {name_of}, declared as "
                f"{expected.__name__} ({declared!r})"
            )

    def check_node(self, node: Node) -> None:
        what = f"Node {node.package} {node.executable}"
        if node.package is None:
            self.problem(f"{what}: give package= (an executable in a package of src/)")
            return
        try:
            module, _ = entry_point(node.package, node.executable)
        except LaunchCheckError as exc:
            self.problem(f"{what}: {exc}")
            return
        try:
            info = node_info(module)
        except LaunchCheckError as exc:
            self.problem(f"{what}: {exc} (a plain program, not a ROS node, needs ExecuteProcess)")
            return
        name = node.name if node.name is not None else info.name
        self.check_condition(node.kwargs.get("condition"), what)
        if node.arguments:
            self.problem(f"{what}: arguments are not checked here: use parameters")
        for item in node.parameters:
            if isinstance(item, dict):
                for key, value in item.items():
                    if key not in info.parameters:
                        self.problem(f"{what}: {name} declares no parameter {key!r}")
                    else:
                        self.check_value_type(name, key, value, info.parameters[key])
                continue
            source = self.share_file(item, f"{what} parameter file")
            if source is None:
                continue
            sections = yaml_sections(source, name)
            if not sections:
                self.problem(f"{what}: {source.name} has no section {name}: or /**: for the node")
            for section in sections:
                for key in sorted(set(section) - set(info.parameters)):
                    self.problem(f"{what}: {source.name}: {name} declares no parameter {key!r}")

    def check_process(self, process: ExecuteProcess) -> None:
        exe = process.cmd[0] if process.cmd else None
        if not isinstance(exe, ExecutableInPackage):
            self.problem(f"ExecuteProcess {process.cmd}: start console scripts with "
                         "ExecutableInPackage(executable, package)")  # fmt: skip
            return
        what = f"ExecuteProcess {exe.package} {exe.executable}"
        self.check_condition(process.kwargs.get("condition"), what)
        args = [self.resolve(a) for a in process.cmd[1:]]
        if not all(isinstance(a, str) for a in args):
            self.problem(f"{what}: arguments {args} do not all resolve to strings")
            return
        try:
            check_program_options(exe.package, exe.executable, args)
        except LaunchCheckError as exc:
            self.problem(f"{what}: {exc}")
        for a in args:
            if a.startswith(SHARE):
                self.share_file(a, f"{what} argument")

    def check_include(self, include: IncludeLaunchDescription, seen: tuple[Path, ...]) -> Any:
        if not isinstance(include.source, PythonLaunchDescriptionSource):
            self.problem("IncludeLaunchDescription: only PythonLaunchDescriptionSource is known")
            return None
        source = self.share_file(include.source.path, "included launch file")
        if source is None:
            return None
        if source in seen:
            self.problem(f"{source.name} includes itself")
            return None
        included = check_launch(source, seen)
        passed = dict(include.launch_arguments)
        for key in sorted(set(passed) - set(included.all_arguments())):
            self.problem(f"passes {key}:= to {source.name}, which declares no such argument")
        return included, {k: self.resolve(v) for k, v in passed.items()}


def check_program_options(package: str, executable: str, args: list[str]) -> None:
    """A console script that is a plain argparse program (not a ROS node) accepts ``args``."""
    module_name, _ = entry_point(package, executable)
    if _node_classes(ast.parse(module_source(module_name).read_text())):
        raise LaunchCheckError(f"{executable} is a ROS node: start it with Node, not as a process")
    module = importlib.import_module(module_name)
    parser = getattr(module, "_parser", None)
    if not callable(parser) or not isinstance(ap := parser(), argparse.ArgumentParser):
        raise LaunchCheckError(f"{module_name} has no _parser() to check the options with")
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            ap.parse_args(args)
    except SystemExit:
        raise LaunchCheckError(
            f"{executable} rejects {args}: {err.getvalue().strip().splitlines()[-1]}"
        ) from None


def check_launch(path: Path, seen: tuple[Path, ...] = ()) -> Launch:
    """Load and check one launch file and what it includes; LaunchCheckError lists the problems."""
    description, state = load(path)
    declared = [a for a in state.actions if isinstance(a, DeclareLaunchArgument)]
    arguments = {a.name: a.default_value for a in declared}
    checker = _Checker(path, arguments)
    if len(arguments) != len(declared):
        checker.problem("a launch argument is declared twice")
    for a in declared:
        if a.default_value is None:
            checker.problem(f"launch argument {a.name} has no default_value")
        if not a.description:
            checker.problem(f"launch argument {a.name} has no description")
    for name in sorted(set(state.configurations) - set(arguments)):
        checker.problem(f"LaunchConfiguration {name!r} is used but not declared")
    returned = {id(e) for e in description.entities}
    top_level = (DeclareLaunchArgument, ExecuteProcess, IncludeLaunchDescription, Node)
    for action in state.actions:
        if isinstance(action, top_level) and id(action) not in returned:
            checker.problem(f"{type(action).__name__} is created but not in the description")
    result = Launch(path, arguments)
    for entity in description.entities:
        if isinstance(entity, Node):
            checker.check_node(entity)
            result.nodes.append(entity)
        elif isinstance(entity, ExecuteProcess):
            checker.check_process(entity)
            result.processes.append(entity)
        elif isinstance(entity, IncludeLaunchDescription):
            checker.check_condition(entity.condition, "IncludeLaunchDescription")
            try:
                included = checker.check_include(entity, (*seen, path))
            except LaunchCheckError as exc:
                checker.problem(str(exc))
                included = None
            if included is not None:
                result.includes.append(included)
        elif not isinstance(entity, DeclareLaunchArgument):
            checker.problem(f"unexpected entity {entity!r} in the description")
    if checker.problems:
        raise LaunchCheckError("\n".join(checker.problems))
    return result


# --------------------------------------------------------------------------- the tests


def test_the_launch_files_exist() -> None:
    names = {p.name for p in LAUNCH_FILES}
    assert {"hexa_sim.launch.py", "hexa_hardware.launch.py", "hexa_suite.launch.py"} <= names
    # setup.py installs every one of them to share/hexa_bringup/launch
    installed = installed_files("hexa_bringup")
    for p in LAUNCH_FILES:
        assert installed.get(f"share/hexa_bringup/launch/{p.name}") == p


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_names_only_what_exists(path: Path) -> None:
    check_launch(path)


def test_sim_launch_runs_target_sim_and_the_whole_suite_over_socketcan() -> None:
    sim = check_launch(LAUNCH_DIR / "hexa_sim.launch.py")
    assert sim.arguments["interface"] == "socketcan"  # virtual buses do not cross processes
    assert sim.arguments["channel"] == "vcan0"
    (target,) = sim.processes
    assert isinstance(target.cmd[0], ExecutableInPackage)
    assert (target.cmd[0].package, target.cmd[0].executable) == ("hexa_hil_bridge", "target_sim")
    nodes = {(n.package, n.executable) for n in sim.all_nodes()}
    assert nodes == {
        ("hexa_hil_bridge", "hil_bridge"),
        ("hexa_controller", "controller"),
        ("hexa_kinematics", "ik_service"),
        ("hexa_recording", "recorder"),
    }
    # target_sim and hil_bridge are on the same bus: both take interface and channel from here
    (_, passed), *_ = sim.includes
    assert passed["interface"] == "socketcan" and passed["channel"] == "vcan0"


def test_hardware_launch_is_can0_without_target_sim() -> None:
    hw = check_launch(LAUNCH_DIR / "hexa_hardware.launch.py")
    assert hw.arguments["interface"] == "socketcan" and hw.arguments["channel"] == "can0"
    assert not hw.processes and not any(inc.processes for inc, _ in hw.includes)
    (_, passed), *_ = hw.includes
    assert passed["channel"] == "can0"
    assert "hil_bridge" in {n.executable for n in hw.all_nodes()}


def test_bridge_is_brought_up_by_its_autostart_parameter() -> None:
    suite = check_launch(LAUNCH_DIR / "hexa_suite.launch.py")
    (bridge,) = [n for n in suite.nodes if n.executable == "hil_bridge"]
    inline = [p for p in bridge.parameters if isinstance(p, dict)]
    assert inline and inline[-1]["autostart"] is True  # a lifecycle node: configure + activate
    assert "autostart" in node_info("hexa_hil_bridge.hil_bridge_node").parameters


def test_node_schemas_agree_with_the_code_and_yaml_files() -> None:
    """Every launched node has a schema, its name is found in its source, and every
    ros__parameters key of a package's config YAML for a node is one that node declares."""
    from hexa_controller.config import ControllerConfig

    assert node_info("hexa_hil_bridge.hil_bridge_node").name == "hil_bridge"
    assert "autostart" in node_info("hexa_hil_bridge.hil_bridge_node").parameters
    controller = node_info("hexa_controller.controller_node")
    assert controller.name == "controller"
    assert set(controller.parameters) == set(ControllerConfig().as_ros_params()) | {
        "manage_bridge",
        "diagnostics_period",
        "feedback_age_from_stamp",
    }
    checked = 0
    launched = {
        (n.package, n.executable) for f in LAUNCH_FILES for n in check_launch(f).all_nodes()
    }
    for package, executable in sorted(launched):
        info = node_info(entry_point(package, executable)[0])
        for path in sorted((SRC / package / "config").glob("*.yaml")):
            for section in yaml_sections(path, info.name):
                assert set(section) <= set(info.parameters), (path, executable)
                checked += 1
    assert checked >= 3  # hil_bridge, controller, ik_service have their parameter files


# A deliberate mistake in a copy of a launch file must make the checker fail, naming it.
MISTAKES = [
    ("hexa_suite", 'executable="controller"', 'executable="controler"', "controler"),
    ("hexa_suite", '"autostart": True', '"autostrat": True', "autostrat"),
    ("hexa_suite", '"autostart": True', '"autostart": "yes"', "autostart gets a str"),
    ("hexa_suite", '_typed("bitrate", int)', '_typed("bitrate", float)', "bitrate"),
    ("hexa_suite", '_typed("record_can", bool)', '_typed("record_cna", bool)', "record_cna"),
    ("hexa_suite", '"controller.yaml"', '"controllr.yaml"', "controllr.yaml"),
    ("hexa_suite", '"ik_service.yaml"', '"geometry.yaml"', "no section ik_service"),
    ("hexa_suite", 'package="hexa_kinematics"', 'package="hexa_kinematic"', "hexa_kinematic"),
    ("hexa_suite", '"path": _typed', '"paht": _typed', "paht"),
    ("hexa_sim", '"--channel",', '"--chanel",', "rejects"),
    ("hexa_sim", '"target_sim.yaml"', '"target.yaml"', "target.yaml"),
    ("hexa_sim", '"hexa_suite.launch.py"', '"hexa_suit.launch.py"', "hexa_suit.launch.py"),
    ("hexa_hardware", '"bitrate": LaunchConfiguration', '"bitrat": LaunchConfiguration', "bitrat"),
    ("hexa_hardware", 'LaunchConfiguration("channel")', 'LaunchConfiguration("chanel")', "chanel"),
]


@pytest.mark.parametrize(("stem", "old", "new", "reported"), MISTAKES)
def test_checker_catches_a_mistake(
    tmp_path: Path, stem: str, old: str, new: str, reported: str
) -> None:
    text = (LAUNCH_DIR / f"{stem}.launch.py").read_text()
    assert text.count(old) == 1, f"{old!r} not once in {stem}.launch.py: update the test"
    copy = tmp_path / f"{stem}.launch.py"
    copy.write_text(text.replace(old, new))
    check_launch(LAUNCH_DIR / f"{stem}.launch.py")  # the original passes
    with pytest.raises(LaunchCheckError, match=reported):
        check_launch(copy)


def test_checker_catches_a_ros_node_started_as_a_process_and_a_program_started_as_node(
    tmp_path: Path,
) -> None:
    text = (LAUNCH_DIR / "hexa_sim.launch.py").read_text()
    copy = tmp_path / "hexa_sim.launch.py"
    copy.write_text(text.replace('executable="target_sim"', 'executable="hil_bridge"'))
    with pytest.raises(LaunchCheckError, match="is a ROS node"):
        check_launch(copy)
    suite = (LAUNCH_DIR / "hexa_suite.launch.py").read_text()
    copy = tmp_path / "hexa_suite.launch.py"
    old = 'package="hexa_recording",\n        executable="recorder"'
    assert old in suite
    copy.write_text(
        suite.replace(old, 'package="hexa_hil_bridge",\n        executable="target_sim"')
    )
    with pytest.raises(LaunchCheckError, match="needs ExecuteProcess"):
        check_launch(copy)


def test_stand_ins_reject_unknown_keywords_like_launch(tmp_path: Path) -> None:
    text = (LAUNCH_DIR / "hexa_suite.launch.py").read_text()
    copy = tmp_path / "hexa_suite.launch.py"
    copy.write_text(
        text.replace("parameters=[LaunchConfiguration", "paramters=[LaunchConfiguration")
    )
    with pytest.raises(TypeError, match="paramters"):
        check_launch(copy)
