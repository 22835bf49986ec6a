"""docker/: the Dockerfile and compose.yaml refer only to things that exist (no Docker engine here).

No image is built on this machine, so these checks read the files:

- Dockerfile: ``FROM ros:jazzy``; every COPY source exists in the build context (the repository
  root, as compose.yaml says) and is not dropped by ``Dockerfile.dockerignore``; RUN commands use
  only known base-image tools, ``source`` only files that exist at that point, ``chmod`` only
  copied files, and pip pins equal to requirements.txt; every package.xml dependency (depend,
  exec/build/buildtool) is installed by apt or pip, is in the base image, or is a workspace
  package; ENTRYPOINT is a copied, executable script whose ``source`` lines exist in the image;
  CMD is a ``ros2 launch``/``ros2 run`` of an existing launch file or console script.
- compose.yaml: every service's build context and dockerfile exist (and the Dockerfile passes the
  checks above), host networking, no extra capabilities or privileges, every command names an
  existing console script or launch file with options/arguments that it accepts and config files
  that the image contains.

The negative tests run the checkers on copies with one deliberate mistake each.
"""

from __future__ import annotations

import fnmatch
import importlib.util
import json
import os
import re
import shlex
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
DOCKER = ROOT / "docker"


def _launch_checks() -> Any:
    """test_launch_files.py (its package metadata and launch-file checker), loaded by path."""
    name = "hexa_test_launch_files_for_docker"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, ROOT / "test" / "test_launch_files.py")
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # dataclasses look their module up
        spec.loader.exec_module(module)
    return sys.modules[name]


lf = _launch_checks()

#: The ROS packages the ros:jazzy image (ros-base, which includes ros-core) has.
BASE_IMAGE_ROS = {
    "action_msgs",  # (rcl_interfaces' repository; rclpy's action module needs it)
    "rosgraph_msgs",  # (rcl_interfaces' repository too: /clock; replay publishes it)
    "ament_cmake", "ament_cmake_python", "ament_index_python", "builtin_interfaces", "launch",
    "launch_ros", "rcl_interfaces", "rclpy", "rosidl_default_generators",
    "rosidl_default_runtime", "ros2cli",
}  # fmt: skip
#: Packages of ros-jazzy-common-interfaces.
COMMON_INTERFACES = {
    "actionlib_msgs", "diagnostic_msgs", "geometry_msgs", "nav_msgs", "sensor_msgs", "shape_msgs",
    "std_msgs", "std_srvs", "stereo_msgs", "trajectory_msgs", "visualization_msgs",
}  # fmt: skip
#: Tools a RUN line may call: in ros:jazzy, or installed by an earlier RUN line (pip).
BASE_TOOLS = {"apt-get", "rm", "chmod", "python3", "colcon", "source", "mkdir", "ln", "cp"}
#: rosdep key -> PyPI name where they differ (the rest: python3-NAME -> NAME; rosdep's pip keys
#: python3-NAME-pip -> NAME, and only pip satisfies those).
PIP_NAMES = {"python3-yaml": "pyyaml", "python3-can": "python-can"}


class DockerCheckError(AssertionError):
    """docker/ refers to something that does not exist; the message lists every problem."""


@dataclass
class Image:
    """What the Dockerfile puts into the image (as far as the checks need it)."""

    workdir: str = "/"
    files: dict[str, Path] = field(default_factory=dict)  #: image path -> context path
    dirs: dict[str, Path] = field(default_factory=dict)  #: image dir -> context dir
    built: set[str] = field(default_factory=set)  #: image files a RUN line produced
    chmodded: set[str] = field(default_factory=set)  #: image files a RUN line chmod-ed
    apt: set[str] = field(default_factory=set)
    pip: dict[str, str] = field(default_factory=dict)  #: name -> pinned version
    entrypoint: list[str] = field(default_factory=list)
    cmd: list[str] = field(default_factory=list)

    def has(self, path: str) -> bool:
        if path in self.files or path in self.built or path in self.dirs:
            return True
        for d, src in self.dirs.items():
            if path.startswith(d.rstrip("/") + "/") and (src / path[len(d) + 1 :]).exists():
                return True
        return False


def instructions(text: str) -> list[tuple[int, str, str]]:
    """``(line, INSTRUCTION, arguments)`` of a Dockerfile (continuations joined, comments out)."""
    out: list[tuple[int, str, str]] = []
    buf, start = "", 0
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not buf and (not line or line.startswith("#")):
            continue
        if buf and line.startswith("#"):
            continue  # a comment inside a continued instruction
        if not buf:
            start = n
        if line.endswith("\\"):
            buf += line[:-1] + " "
            continue
        buf += line
        word, _, rest = buf.partition(" ")
        out.append((start, word.upper(), rest.strip()))
        buf = ""
    if buf:
        raise DockerCheckError("Dockerfile ends inside a continued line")
    return out


def _ignored(rel: str, patterns: list[str]) -> bool:
    parts = Path(rel).parts
    prefixes = ["/".join(parts[: i + 1]) for i in range(len(parts))]
    for pat in patterns:
        for p in prefixes:
            if fnmatch.fnmatch(p, pat) or (
                pat.startswith("**/") and fnmatch.fnmatch(Path(p).name, pat[3:])
            ):
                return True
    return False


def dockerignore(dockerfile: Path) -> list[str]:
    """Patterns of ``<Dockerfile>.dockerignore`` (BuildKit), else of the context's .dockerignore."""
    for candidate in (
        dockerfile.with_name(dockerfile.name + ".dockerignore"),
        ROOT / ".dockerignore",
    ):
        if candidate.is_file():
            lines = candidate.read_text().splitlines()
            return [ln.strip().rstrip("/") for ln in lines if ln.strip() and not ln.startswith("#")]
    return []


def _commands(shell: str) -> list[list[str]]:
    """The simple commands of a RUN line (split at &&, ||, ;)."""
    out, cur = [], []
    for tok in shlex.split(shell, posix=True):
        if tok in ("&&", "||", ";"):
            if cur:
                out.append(cur)
            cur = []
        else:
            cur.append(tok)
    if cur:
        out.append(cur)
    return out


def requirements_pins() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "requirements.txt").read_text().splitlines():
        m = re.match(r"^([A-Za-z0-9_.\-]+)(\[[^\]]*\])?==([^\s#]+)", line.strip())
        if m:
            pins[m.group(1).lower()] = m.group(3)
    return pins


def check_dockerfile(text: str, context: Path, dockerfile: Path) -> Image:
    """Check a Dockerfile's text against its build context; returns what the image holds."""
    problems: list[str] = []
    image = Image()
    steps = instructions(text)
    if not steps or steps[0][1] != "FROM" or steps[0][2] != "ros:jazzy":
        problems.append("the first instruction must be FROM ros:jazzy")
    ignore = dockerignore(dockerfile)
    pins = requirements_pins()

    def image_path(p: str) -> str:
        return os.path.normpath(p if p.startswith("/") else f"{image.workdir}/{p}")

    for line, word, args in steps:
        where = f"Dockerfile:{line}"
        if word == "WORKDIR":
            image.workdir = image_path(args)
        elif word in ("COPY", "ADD"):
            parts = [a for a in shlex.split(args) if not a.startswith("--")]
            if any(a.startswith("--from") for a in shlex.split(args)):
                problems.append(f"{where}: COPY --from is not checked here")
                continue
            *sources, dest = parts
            for src in sources:
                matches = sorted(context.glob(src.rstrip("/"))) if src.rstrip("/") else []
                if not matches:
                    problems.append(f"{where}: {word} source {src} does not exist in {context}")
                    continue
                for m in matches:
                    rel = m.relative_to(context).as_posix()
                    if _ignored(rel, ignore):
                        problems.append(f"{where}: {src} is excluded by the dockerignore file")
                    target = image_path(dest)
                    if m.is_dir():
                        image.dirs[target] = m
                    elif dest.endswith("/"):
                        image.files[f"{target}/{m.name}"] = m
                    else:
                        image.files[target] = m
        elif word == "RUN":
            for cmd in _commands(args):
                tool = cmd[0]
                if tool not in BASE_TOOLS:
                    problems.append(f"{where}: {tool} is not a known tool of the image")
                elif tool == "source" and not _sourceable(cmd[1], image, image_path(cmd[1])):
                    problems.append(f"{where}: source {cmd[1]}: no such file at this point")
                elif tool == "chmod":
                    if not image.has(image_path(cmd[-1])):
                        problems.append(f"{where}: chmod {cmd[-1]}: not copied into the image")
                    image.chmodded.add(image_path(cmd[-1]))
                elif tool == "apt-get" and "install" in cmd:
                    image.apt |= {a for a in cmd[cmd.index("install") + 1 :] if a[0] != "-"}
                elif tool == "python3" and cmd[1:4] == ["-m", "pip", "install"]:
                    for req in (a for a in cmd[4:] if not a.startswith("-")):
                        name, sep, version = req.partition("==")
                        if not sep:
                            problems.append(f"{where}: pip {req}: pin the version")
                        elif pins.get(name.lower()) != version:
                            problems.append(
                                f"{where}: pip {req}: requirements.txt pins "
                                f"{name}=={pins.get(name.lower())}"
                            )
                        image.pip[name.lower()] = version
                elif tool == "colcon" and cmd[1:2] == ["build"]:
                    for opt in ("--packages-select", "--packages-up-to", "--packages-skip"):
                        if opt in cmd:
                            for pkg in cmd[cmd.index(opt) + 1 :]:
                                if pkg.startswith("-"):
                                    break
                                if pkg not in lf.ros_packages():
                                    problems.append(f"{where}: colcon: no package {pkg}")
                    base = cmd[cmd.index("--base-paths") + 1] if "--base-paths" in cmd else "."
                    if not image.has(image_path(base)):
                        problems.append(f"{where}: colcon --base-paths {base}: not in the image")
                    if not image.has(image_path("colcon.meta")):
                        problems.append(f"{where}: colcon.meta is not in the working directory")
                    image.built.add(image_path("install/setup.bash"))
        elif word in ("ENTRYPOINT", "CMD"):
            try:
                argv = json.loads(args)
            except json.JSONDecodeError:
                problems.append(f"{where}: {word} must be in JSON (exec) form")
                continue
            if word == "ENTRYPOINT":
                image.entrypoint = argv
            else:
                image.cmd = argv
    problems += _check_entrypoint(image)
    if image.cmd:
        problems += [f"CMD: {p}" for p in check_ros_command(image.cmd, image)]
    problems += _check_dependencies(image)
    if problems:
        raise DockerCheckError("\n".join(problems))
    return image


def _sourceable(path: str, image: Image, in_image: str) -> bool:
    return path == "/opt/ros/jazzy/setup.bash" or image.has(in_image)


def _check_entrypoint(image: Image) -> list[str]:
    if not image.entrypoint:
        return ["no ENTRYPOINT (one that sources the workspace)"]
    script = image.files.get(image.entrypoint[0])
    if script is None:
        return [f"ENTRYPOINT {image.entrypoint[0]} is not a file copied into the image"]
    problems = []
    if not os.access(script, os.X_OK) and image.entrypoint[0] not in image.chmodded:
        problems.append(f"ENTRYPOINT {script.relative_to(ROOT)} is not executable (chmod 755)")
    text = script.read_text()
    for sourced in re.findall(r"^\s*(?:source|\.)\s+(\S+)", text, re.M):
        if not _sourceable(sourced, image, sourced):
            problems.append(f"ENTRYPOINT script sources {sourced}, which the image does not have")
    if "install/setup.bash" not in text:
        problems.append("ENTRYPOINT script does not source the workspace's install/setup.bash")
    if 'exec "$@"' not in text:
        problems.append('ENTRYPOINT script does not end with exec "$@" (CMD would not run)')
    return problems


def _check_dependencies(image: Image) -> list[str]:
    """Every package.xml dependency is satisfied by the image."""
    problems = []
    workspace = set(lf.ros_packages())
    tags = ("depend", "exec_depend", "build_depend", "buildtool_depend", "build_export_depend")
    for pkg in sorted(workspace):
        root = ET.parse(ROOT / "src" / pkg / "package.xml").getroot()
        for tag in tags:
            for dep in (e.text or "" for e in root.iter(tag)):
                if dep in workspace or dep in BASE_IMAGE_ROS:
                    continue
                if dep.startswith("python3-") and dep.endswith("-pip"):
                    if dep[len("python3-") : -len("-pip")] in image.pip:
                        continue
                elif dep.startswith("python3-"):
                    pip_name = PIP_NAMES.get(dep, dep[len("python3-") :])
                    if dep in image.apt or pip_name in image.pip:
                        continue
                elif f"ros-jazzy-{dep.replace('_', '-')}" in image.apt:
                    continue
                elif dep in COMMON_INTERFACES and "ros-jazzy-common-interfaces" in image.apt:
                    continue
                problems.append(f"{pkg}/package.xml {tag} {dep}: not installed in the image")
    return problems


def _installed_source(path: str, image: Image) -> Path | None:
    """The source file behind an image path under <workdir>/install/<pkg>/share/<pkg>/..."""
    m = re.match(rf"^{re.escape(image.workdir)}/install/([^/]+)/share/(\1/.+)$", path)
    if m is None:
        return None
    return lf.share_source(f"{lf.SHARE}/{m.group(2)}")


def check_ros_command(argv: list[str], image: Image) -> list[str]:
    """Problems of a ``ros2 launch`` / ``ros2 run`` command line run in the image."""
    problems: list[str] = []
    if argv[:2] == ["ros2", "launch"] and len(argv) >= 4:
        pkg, name, rest = argv[2], argv[3], argv[4:]
        launch_file = None
        if pkg in lf.ros_packages():
            launch_file = lf.installed_files(pkg).get(f"share/{pkg}/launch/{name}")
        if launch_file is None:
            return [f"{pkg} installs no launch file {name}"]
        try:
            launch = lf.check_launch(launch_file)
        except lf.LaunchCheckError as exc:
            return [f"{name}: {exc}"]
        declared = launch.all_arguments()
        for arg in rest:
            key, sep, value = arg.partition(":=")
            if not sep:
                problems.append(f"{name}: {arg!r} is not name:=value")
            elif key not in declared:
                problems.append(f"{name} declares no launch argument {key!r}")
            elif value.startswith("/hexa_ws/install/"):
                problems += _path_problems(value, image)
        return problems
    if argv[:2] == ["ros2", "run"] and len(argv) >= 4:
        pkg, exe, rest = argv[2], argv[3], argv[4:]
        try:
            lf.check_program_options(pkg, exe, rest)
        except lf.LaunchCheckError as exc:
            return [f"ros2 run {pkg} {exe}: {exc}"]
        for arg in rest:
            if arg.startswith("/"):
                problems += _path_problems(arg, image)
        return problems
    return [f"{' '.join(argv)}: not a ros2 launch / ros2 run command of the workspace"]


def _path_problems(path: str, image: Image) -> list[str]:
    try:
        if _installed_source(path, image) is None:
            return [f"{path}: not a file the workspace installs under {image.workdir}/install"]
    except lf.LaunchCheckError as exc:
        return [str(exc)]
    return []


_VAR = re.compile(r"\$\{(\w+)(?::?-([^}]*))?\}")


def interpolate(value: str) -> str:
    """compose's ``${VAR:-default}`` with the defaults (the checks do not read the environment)."""

    def sub(m: re.Match[str]) -> str:
        if m.group(2) is None:
            raise DockerCheckError(f"{m.group(0)}: give a default (${{{m.group(1)}:-...}})")
        return m.group(2)

    return _VAR.sub(sub, value)


def check_compose(text: str, compose_dir: Path) -> dict[str, list[str]]:
    """Check compose.yaml's text (its folder: ``compose_dir``); returns each service's command."""
    problems: list[str] = []
    data = yaml.safe_load(text)
    services = data.get("services") or {}
    if not services:
        raise DockerCheckError("compose.yaml has no services")
    commands: dict[str, list[str]] = {}
    images: dict[Path, Image] = {}
    for name, svc in services.items():
        where = f"service {name}"
        build = svc.get("build")
        if not isinstance(build, dict):
            problems.append(f"{where}: needs build: with context and dockerfile")
            continue
        context = (compose_dir / build.get("context", ".")).resolve()
        dockerfile = context / build.get("dockerfile", "Dockerfile")
        if not dockerfile.is_file():
            problems.append(f"{where}: dockerfile {dockerfile} does not exist")
            continue
        if dockerfile not in images:
            try:
                images[dockerfile] = check_dockerfile(dockerfile.read_text(), context, dockerfile)
            except DockerCheckError as exc:
                problems.append(f"{where}: {dockerfile.name} (context {context}): {exc}")
                continue
        image = images[dockerfile]
        if svc.get("network_mode") != "host":
            problems.append(f"{where}: network_mode must be host (vcan0 is in the host's netns)")
        for key in ("cap_add", "privileged", "devices"):
            if svc.get(key):
                problems.append(f"{where}: {key} is not needed for an existing vcan (README.md)")
        for dep in svc.get("depends_on") or []:
            if dep not in services:
                problems.append(f"{where}: depends_on {dep}, which is no service")
        for key, value in (svc.get("environment") or {}).items():
            try:
                interpolate(str(value))
            except DockerCheckError as exc:
                problems.append(f"{where}: environment {key}: {exc}")
        raw = svc.get("command", image.cmd)
        argv = shlex.split(raw) if isinstance(raw, str) else [str(a) for a in raw]
        try:
            argv = [interpolate(a) for a in argv]
        except DockerCheckError as exc:
            problems.append(f"{where}: {exc}")
            continue
        commands[name] = argv
        problems += [f"{where}: {p}" for p in check_ros_command(argv, image)]
    if problems:
        raise DockerCheckError("\n".join(problems))
    return commands


# --------------------------------------------------------------------------- the tests


def _option(argv: list[str], name: str) -> str:
    return argv[argv.index(name) + 1]


def _launch_arg(argv: list[str], name: str) -> str | None:
    values = [a.partition(":=")[2] for a in argv if a.startswith(f"{name}:=")]
    return values[-1] if values else None


def test_dockerfile_refers_only_to_what_exists() -> None:
    path = DOCKER / "Dockerfile"
    image = check_dockerfile(path.read_text(), ROOT, path)
    assert image.workdir == "/hexa_ws"
    assert {"/hexa_ws/colcon.meta", "/hexa_entrypoint.sh"} <= set(image.files)
    assert image.dirs["/hexa_ws/src"] == ROOT / "src"
    assert image.cmd[:4] == ["ros2", "launch", "hexa_bringup", "hexa_sim.launch.py"]


def test_the_build_context_leaves_out_the_venv_and_build_outputs() -> None:
    patterns = dockerignore(DOCKER / "Dockerfile")
    for rel in (".venv", "build", "install", "log", "src/hexa_kinematics/hexa_kinematics/x.so"):
        assert _ignored(rel, patterns), rel
    assert not _ignored("src/hexa_hil_bridge/protocol/hexa.dbc", patterns)


def test_compose_runs_target_sim_and_the_suite_on_one_vcan() -> None:
    path = DOCKER / "compose.yaml"
    commands = check_compose(path.read_text(), DOCKER)
    target, suite = commands["target_sim"], commands["suite"]
    assert target[:4] == ["ros2", "run", "hexa_hil_bridge", "target_sim"]
    assert suite[:4] == ["ros2", "launch", "hexa_bringup", "hexa_sim.launch.py"]
    # one target on the bus: the suite's launch must not start a second target_sim
    assert _launch_arg(suite, "target_sim") == "false"
    assert _option(target, "--interface") == "socketcan"
    channel = _option(target, "--channel")
    assert channel == "vcan0" and (_launch_arg(suite, "channel") or "vcan0") == channel


def test_docker_readme_says_the_image_was_never_built_here() -> None:
    text = (DOCKER / "README.md").read_text()
    assert "no Docker engine" in text and "never built" in text
    for needed in ("modprobe vcan", "NET_ADMIN", "docker compose", "Dockerfile.dockerignore"):
        assert needed in text, needed


DOCKERFILE_MISTAKES = [
    ("COPY colcon.meta ./", "COPY colcon.mta ./", "colcon.mta does not exist"),
    ("COPY src/ src/", "COPY sources/ src/", "sources/ does not exist"),
    ("COPY src/ src/", "COPY .venv/ src/", "excluded by the dockerignore"),
    ("COPY docker/entrypoint.sh", "COPY docker/entry.sh", "docker/entry.sh does not exist"),
    ("RUN chmod 755 /hexa_entrypoint.sh", "RUN chmod 755 /entrypoint.sh", "chmod /entrypoint.sh"),
    ('ENTRYPOINT ["/hexa_entrypoint.sh"]', 'ENTRYPOINT ["/entrypoint.sh"]', "/entrypoint.sh"),
    ("hexa_sim.launch.py", "hexa_simulation.launch.py", "no launch file hexa_simulation"),
    ('"hexa_bringup", "hexa_sim', '"hexa_brinup", "hexa_sim', "installs no launch file"),
    ("mcap==1.6.0", "mcap==1.5.0", "requirements.txt pins mcap==1.6.0"),
    ("        python3-can \\\n", "", "python3-can: not installed"),
    ("        cantools==45.1.0 \\\n", "", "python3-cantools-pip: not installed"),
    ("        ros-jazzy-common-interfaces \\\n", "", "sensor_msgs: not installed"),
    ("FROM ros:jazzy", "FROM ros:humble", "FROM ros:jazzy"),
    ("source /opt/ros/jazzy/setup.bash", "source /opt/ros/jazzy/setup.sh", "setup.sh"),
    ("colcon build --base-paths src", "colcon build --base-paths source", "--base-paths source"),
]


@pytest.mark.parametrize(("old", "new", "reported"), DOCKERFILE_MISTAKES)
def test_dockerfile_checker_catches_a_mistake(tmp_path: Path, old: str, new: str, reported: str):
    path = DOCKER / "Dockerfile"
    text = path.read_text()
    assert old in text, f"{old!r} not in the Dockerfile: update the test"
    check_dockerfile(text, ROOT, path)  # the original passes
    with pytest.raises(DockerCheckError, match=re.escape(reported)):
        check_dockerfile(text.replace(old, new, 1), ROOT, path)


COMPOSE_MISTAKES = [
    ("context: ..", "context: .", "does not exist"),
    ("dockerfile: docker/Dockerfile", "dockerfile: docker/Dockerfle", "Dockerfle does not exist"),
    ("depends_on:\n      - target_sim", "depends_on:\n      - targetsim", "depends_on targetsim"),
    (
        "      - target_sim\n      - --interface",
        "      - target-sim\n      - --interface",
        "no console script 'target-sim'",
    ),  # fmt: skip
    ("      - --channel\n", "      - --chanel\n", "rejects"),
    ("config/target_sim.yaml", "config/target.yaml", "installs no share/hexa_hil_bridge"),
    ("channel:=${CAN_CHANNEL", "chanel:=${CAN_CHANNEL", "no launch argument 'chanel'"),
    ("${ROS_DOMAIN_ID:-73}", "${ROS_DOMAIN_ID}", "give a default"),
    ("  network_mode: host\n", "", "network_mode must be host"),
    ("    ipc: host\n", "    ipc: host\n    cap_add: [NET_ADMIN]\n", "cap_add is not needed"),
]


@pytest.mark.parametrize(("old", "new", "reported"), COMPOSE_MISTAKES)
def test_compose_checker_catches_a_mistake(old: str, new: str, reported: str) -> None:
    text = (DOCKER / "compose.yaml").read_text()
    assert text.count(old) == 1, f"{old!r} not once in compose.yaml: update the test"
    check_compose(text, DOCKER)  # the original passes
    with pytest.raises(DockerCheckError, match=re.escape(reported)):
        check_compose(text.replace(old, new), DOCKER)
