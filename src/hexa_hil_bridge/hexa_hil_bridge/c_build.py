"""Building the C target (``firmware_c/``) with gcc, on first use, into a cache folder.

The folder is keyed by a hash of the sources, the codec that ``cantools generate_c_source``
generates from hexa.dbc at build time, the flags and the compiler: ``$HEXA_CACHE_DIR``, else
``$XDG_CACHE_HOME/hexa``, else ``~/.cache/hexa``, then ``target-<hash>/`` with
``libhexa_target.so`` and ``hexa_target``. :func:`build` builds (or finds) both.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from . import protocol as p
from .errors import HilBridgeError

#: flags of every build; -ffp-contract=off: no fused multiply-add, results equal plant.py's
CFLAGS = (
    "-std=c99",
    "-O2",
    "-Wall",
    "-Wextra",
    "-Wpedantic",
    "-Werror",
    "-fPIC",
    "-ffp-contract=off",
)
#: the firmware core (also the ctypes library)
CORE_SOURCES = (
    "hexa_bytes.c",
    "hexa_rng.c",
    "hexa_plant.c",
    "hexa_mechanism.c",
    "hexa_firmware.c",
    "hexa_firmware_config.c",
    "hexa_receive.c",
    "hexa_config.c",
    "lockstep.c",
)
#: the executable adds the HAL and its main
EXE_SOURCES = CORE_SOURCES + ("hal_time.c", "hal_socketcan.c", "hal_ipc.c", "main.c")
LIBRARY_NAME = "libhexa_target.so"
EXECUTABLE_NAME = "hexa_target"
_PACKAGE = "hexa_hil_bridge"


class BuildError(HilBridgeError, RuntimeError):
    """The C target could not be generated or compiled (the message has the compiler output)."""


# -------------------------------------------------------------------------------- locations


def source_dir() -> Path:
    """The C sources: ``$HEXA_FIRMWARE_C_DIR``, the installed share/ copy, else the source tree."""
    env = os.environ.get("HEXA_FIRMWARE_C_DIR")
    if env:
        return Path(env)
    try:
        from ament_index_python.packages import get_package_share_directory

        installed = Path(get_package_share_directory(_PACKAGE)) / "firmware_c"
        if (installed / "hexa_firmware.c").is_file():
            return installed
    except (ImportError, LookupError, ValueError):
        pass
    return Path(__file__).resolve().parents[1] / "firmware_c"


def dynamics_dir() -> Path:
    """The mechanism's dynamics in C (``hexa_dynamics.c/.h``): hexa_kinematics' own source, so
    the plant and the Python package run one implementation."""
    import importlib.util

    spec = importlib.util.find_spec("hexa_kinematics")
    if spec is None or not spec.submodule_search_locations:
        raise BuildError("hexa_kinematics is not importable: its hexa_dynamics.c is needed")
    return Path(next(iter(spec.submodule_search_locations))) / "dynamics"


DYNAMICS_SOURCES = ("hexa_dynamics.c",)


def cache_root() -> Path:
    """``$HEXA_CACHE_DIR``, else ``$XDG_CACHE_HOME/hexa``, else ``~/.cache/hexa``."""
    env = os.environ.get("HEXA_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "hexa"


@dataclass(frozen=True)
class BuildPaths:
    """Where a build is: its directory, the shared library, the executable, the codec."""

    directory: Path
    library: Path
    executable: Path
    codec_dir: Path


def _compiler() -> str:
    cc = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if not cc:
        raise BuildError("no C compiler: install gcc (or set CC)")
    return cc


def _run(cmd: Sequence[str], what: str) -> None:
    proc = subprocess.run(list(cmd), capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"{what} failed:\n{' '.join(cmd)}\n{proc.stdout}{proc.stderr}")


def _digest(parts: Iterable[bytes]) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(len(part).to_bytes(8, "little"))
        h.update(part)
    return h.hexdigest()[:16]


def _generate_codec(root: Path) -> Path:
    """hexa.h/hexa.c from the DBC (cantools), cached by DBC content and cantools version."""
    from importlib.metadata import version

    dbc = p.dbc_path()
    key = _digest([dbc.read_bytes(), version("cantools").encode()])
    out = root / f"codec-{key}"
    if (out / "hexa.c").is_file() and (out / "hexa.h").is_file():
        return out
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="codec-tmp-", dir=root))
    try:
        _run(
            [sys.executable, "-m", "cantools", "generate_c_source", "--database-name", "hexa"]
            + ["-o", str(tmp), str(dbc)],
            "cantools generate_c_source",
        )
        try:
            tmp.rename(out)
        except OSError:  # another process was faster: use its copy
            pass
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


_BUILT: dict[tuple[str, str], BuildPaths] = {}


def build(force: bool = False) -> BuildPaths:
    """Build (or find in the cache) the shared library and the executable; returns their paths.

    ``force``: compile again even if the cache has this build. Raises BuildError.
    """
    src = source_dir()
    root = cache_root()
    memo = (str(src), str(root))
    if not force and memo in _BUILT and _BUILT[memo].library.is_file():
        return _BUILT[memo]
    cc = _compiler()
    codec = _generate_codec(root)
    names = sorted({*EXE_SOURCES, *(f.name for f in src.glob("*.h"))})
    missing = [n for n in names if not (src / n).is_file()]
    if missing:
        raise BuildError(f"{src}: missing C sources {missing}")
    dyn = dynamics_dir()
    parts = [n.encode() + b"\0" + (src / n).read_bytes() for n in names]
    parts += [(dyn / n).read_bytes() for n in (*DYNAMICS_SOURCES, "hexa_dynamics.h")]
    parts += [(codec / n).read_bytes() for n in ("hexa.h", "hexa.c")]
    parts += [" ".join((cc, *CFLAGS)).encode(), _compiler_version(cc).encode()]
    out = root / f"target-{_digest(parts)}"
    paths = BuildPaths(out, out / LIBRARY_NAME, out / EXECUTABLE_NAME, codec)
    if force or not (paths.library.is_file() and paths.executable.is_file()):
        root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix="target-tmp-", dir=root))
        try:
            inc = ["-I", str(codec), "-I", str(src), "-I", str(dyn)]
            shared = [str(codec / "hexa.c"), *(str(dyn / n) for n in DYNAMICS_SOURCES)]
            core = [*shared, *(str(src / n) for n in CORE_SOURCES)]
            exe = [*shared, *(str(src / n) for n in EXE_SOURCES)]
            _run([cc, *CFLAGS, *inc, "-shared", "-o", str(tmp / LIBRARY_NAME), *core, "-lm"], "gcc")
            _run([cc, *CFLAGS, *inc, "-o", str(tmp / EXECUTABLE_NAME), *exe, "-lm"], "gcc")
            if force and out.exists():
                shutil.rmtree(out, ignore_errors=True)
            try:
                tmp.rename(out)
            except OSError:  # built concurrently by another process: same sources, same result
                pass
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    _BUILT[memo] = paths
    return paths


def _compiler_version(cc: str) -> str:
    proc = subprocess.run([cc, "--version"], capture_output=True, text=True)
    return proc.stdout.splitlines()[0] if proc.stdout else cc


def executable_path() -> Path:
    """The ``hexa_target`` executable (built on demand)."""
    return build().executable


# -------------------------------------------------------------------------------- configuration
