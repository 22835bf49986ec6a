"""The simulated target in portable C (``firmware_c/``): build, ctypes wrapper, executable.

The C sources (firmware + plant, the same behaviour as :mod:`.firmware` and :mod:`.plant`, which
stay the test oracle) are compiled with gcc on first use (:mod:`.c_build`, re-exported here).

* :func:`build` builds (or finds) both and returns their paths; :func:`executable_path`.
* :class:`CFirmware`: the C firmware in lockstep through ctypes, with the public surface of
  :class:`~hexa_hil_bridge.firmware.Firmware` that tests and lockstep runs use.
* :func:`config_items` / :func:`write_config`: a :class:`~.target_config.TargetConfig` as the
  ``key = value`` text the C side reads (the executable's ``--config FILE``; the wrapper passes
  the same pairs through ctypes), so both read target_sim.yaml through the same dataclasses.

``python -m hexa_hil_bridge.c_target --build`` builds and prints the paths;
``--write-config YAML OUT`` converts a target_sim YAML into the executable's config file.
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import math
import sys
from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

from . import protocol as p
from .c_build import (
    CFLAGS,
    BuildError,
    BuildPaths,
    build,
    cache_root,
    executable_path,
    source_dir,
)
from .firmware import FaultInjection, FirmwareConfigError
from .plant import NUM_AXES, home_angles
from .target_config import TargetConfig

__all__ = [
    "CFLAGS",
    "BuildError",
    "BuildPaths",
    "CFirmware",
    "build",
    "cache_root",
    "config_items",
    "executable_path",
    "main",
    "source_dir",
    "write_config",
]

REJECT_NAMES = ("unknown_id", "length", "crc", "counter", "range", "version")
_RX_RESULTS: tuple[str | None, ...] = (None, *REJECT_NAMES, "dropped", "boot")


def _text(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def config_items(
    config: TargetConfig, initial_positions: Sequence[float] | None = None
) -> list[tuple[str, str]]:
    """The ``key = value`` pairs of ``config`` for the C side (floats exact, as repr()).

    ``initial_positions`` [rad] overrides ``config.initial_positions_deg``; without either, the
    default geometry's home angles (as TargetSim does).
    """
    if initial_positions is not None:
        q0 = [float(x) for x in initial_positions]
    elif config.initial_positions_deg is not None:
        q0 = [math.radians(x) for x in config.initial_positions_deg]
    else:
        q0 = [float(x) for x in home_angles()]
    if len(q0) != NUM_AXES:
        raise FirmwareConfigError(f"initial_positions: need six angles, got {len(q0)}")
    items = [("rate_hz", _text(config.rate_hz)), ("initial_positions_rad", ",".join(map(repr, q0)))]
    for section, obj in (
        ("plant", config.plant),
        ("firmware", config.firmware),
        ("faults", config.faults),
    ):
        items += [(f"{section}.{f.name}", _text(getattr(obj, f.name))) for f in fields(obj)]
    return items + config.mechanism.c_items()


def write_config(
    config: TargetConfig, path: str | Path, initial_positions: Sequence[float] | None = None
) -> Path:
    """Write the executable's ``--config`` file for ``config``; returns the path."""
    lines = ["# hexa_target configuration (written by hexa_hil_bridge.c_target from TargetConfig)"]
    lines += [f"{k} = {v}" for k, v in config_items(config, initial_positions)]
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path


# -------------------------------------------------------------------------------- ctypes


class _Frame(ctypes.Structure):
    _fields_ = [("id", ctypes.c_uint32), ("len", ctypes.c_uint16), ("data", ctypes.c_uint8 * 8)]


_D6 = ctypes.c_double * NUM_AXES
_I6 = ctypes.c_int32 * NUM_AXES


class _Info(ctypes.Structure):
    """lockstep.h hexa_info_t (its size is checked against the library's)."""

    _fields_ = [
        ("time", ctypes.c_double),
        ("dt", ctypes.c_double),
        ("plant_time", ctypes.c_double),
        ("reboot_at", ctypes.c_double),
        ("output", _D6),
        ("applied", _D6),
        ("velocity", _D6),
        ("q", _D6),
        ("v", _D6),
        ("current", _D6),
        ("cycle", ctypes.c_int64),
        ("counts", ctypes.c_int64 * NUM_AXES),
        ("state", ctypes.c_int32),
        ("brake", ctypes.c_int32),
        ("last_command_counter", ctypes.c_int32),
        ("status_counter", ctypes.c_int32),
        ("faults_word", ctypes.c_uint32),
        ("boot_count", ctypes.c_uint32),
        ("rejected", ctypes.c_uint32),
        ("tec", ctypes.c_uint32),
        ("rec", ctypes.c_uint32),
        ("frames_received", ctypes.c_uint32),
        ("frames_sent", ctypes.c_uint32),
        ("rx_dropped", ctypes.c_uint32),
        ("tx_dropped", ctypes.c_uint32),
        ("ignored_in_boot", ctypes.c_uint32),
        ("mode_events_lost", ctypes.c_uint32),
        ("tx_overflow", ctypes.c_uint32),
        ("rejections", ctypes.c_uint32 * 6),
        ("accepted", ctypes.c_uint32 * 3),
        ("saturated", _I6),
        ("stuck", _I6),
        ("axis_fault", _I6),
        ("has_reboot_at", ctypes.c_int32),
    ]


_LIBS: dict[str, ctypes.CDLL] = {}


def _load(path: Path | None = None) -> ctypes.CDLL:
    lib_path = str(path if path is not None else build().library)
    if lib_path in _LIBS:
        return _LIBS[lib_path]
    lib = ctypes.CDLL(lib_path)
    vp, sz, u32, ci, cp = (
        ctypes.c_void_p,
        ctypes.c_size_t,
        ctypes.c_uint32,
        ctypes.c_int,
        ctypes.c_char_p,
    )
    sigs: dict[str, tuple[Any, list[Any]]] = {
        "hexa_api_sizeof_target": (sz, []),
        "hexa_api_sizeof_config": (sz, []),
        "hexa_api_sizeof_info": (sz, []),
        "hexa_api_sizeof_frame": (sz, []),
        "hexa_api_max_step_frames": (sz, []),
        "hexa_api_config_defaults": (None, [vp]),
        "hexa_api_config_set": (ci, [vp, cp, cp, cp, sz]),
        "hexa_api_init": (ci, [vp, vp, cp, sz]),
        "hexa_api_receive": (ci, [vp, u32, ctypes.c_uint, cp, sz]),
        "hexa_api_step": (sz, [vp, ctypes.POINTER(_Frame), sz]),
        "hexa_api_reboot": (None, [vp]),
        "hexa_api_set_bus_state": (None, [vp, ci, ci, ci]),
        "hexa_api_set_faults": (ci, [vp, cp, cp, sz]),
        "hexa_api_info": (None, [vp, ctypes.POINTER(_Info)]),
        "hexa_api_discrete": (None, [vp, ctypes.POINTER(ctypes.c_double * 10)]),
    }
    for name, (restype, argtypes) in sigs.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = restype, argtypes
    if lib.hexa_api_sizeof_info() != ctypes.sizeof(_Info):
        raise BuildError("hexa_info_t and c_target._Info differ: rebuild (build(force=True))")
    if lib.hexa_api_sizeof_frame() != ctypes.sizeof(_Frame):
        raise BuildError("hexa_frame_t and c_target._Frame differ")
    _LIBS[lib_path] = lib
    return lib


def _buffer(size: int) -> ctypes.Array[ctypes.c_uint64]:
    """Zeroed storage of ``size`` bytes, 8-byte aligned (the C structs hold int64/double)."""
    return (ctypes.c_uint64 * ((size + 7) // 8))()


class _PlantView:
    """The C plant's state, read-only, named as :class:`~hexa_hil_bridge.plant.Plant`'s."""

    def __init__(self, fw: CFirmware) -> None:
        self._fw = fw

    @property
    def q(self) -> list[float]:
        return list(self._fw.info().q)

    @property
    def v(self) -> list[float]:
        return list(self._fw.info().v)

    @property
    def current(self) -> list[float]:
        return list(self._fw.info().current)

    @property
    def saturated(self) -> list[bool]:
        return [bool(x) for x in self._fw.info().saturated]

    @property
    def stuck(self) -> list[bool]:
        return [bool(x) for x in self._fw.info().stuck]

    @property
    def time(self) -> float:
        return float(self._fw.info().plant_time)

    @property
    def torque(self) -> list[float]:
        return list(self._fw.info().applied)

    def encoder_counts(self) -> list[int]:
        scale = self._fw.config.plant.counts_per_rev / (2.0 * math.pi)
        return [math.floor(x * scale) for x in self.q]


class CFirmware:
    """The C firmware and plant in lockstep (ctypes), like :class:`~.firmware.Firmware`.

    ``receive(id, data)`` hands it one frame and returns None or the reason (as Firmware);
    ``step()`` runs one cycle and returns ``[(id, data), ...]``. State is read from the C side
    (:meth:`info`), so it is current after every call. ``initial_positions`` [rad] overrides
    the config's (default: the geometry's home angles, as TargetSim).
    """

    def __init__(
        self,
        config: TargetConfig | None = None,
        *,
        initial_positions: Sequence[float] | None = None,
        library: Path | None = None,
    ) -> None:
        self.config = config if config is not None else TargetConfig()
        lib = self._lib = _load(library)
        self._cfg = _buffer(lib.hexa_api_sizeof_config())
        lib.hexa_api_config_defaults(self._cfg)
        err = ctypes.create_string_buffer(400)
        for key, value in config_items(self.config, initial_positions):
            if lib.hexa_api_config_set(self._cfg, key.encode(), value.encode(), err, 400):
                raise FirmwareConfigError(err.value.decode())
        self._t = _buffer(lib.hexa_api_sizeof_target())
        if lib.hexa_api_init(self._t, self._cfg, err, 400):
            raise FirmwareConfigError(err.value.decode())
        self._max = int(lib.hexa_api_max_step_frames())
        self._frames = (_Frame * self._max)()
        self._info = _Info()
        self._faults = dataclasses.replace(self.config.faults)
        self.plant = _PlantView(self)

    # ---------------------------------------------------------------- the cycle

    def receive(
        self,
        arbitration_id: int,
        data: bytes | bytearray,
        *,
        is_extended_id: bool = False,
        is_remote_frame: bool = False,
    ) -> str | None:
        """Handle one received frame; None if accepted, else the reason (as Firmware.receive)."""
        flags = (1 if is_extended_id else 0) | (2 if is_remote_frame else 0)
        raw = bytes(data)
        rc = self._lib.hexa_api_receive(self._t, arbitration_id & 0xFFFFFFFF, flags, raw, len(raw))
        return _RX_RESULTS[rc]

    def step(self) -> list[tuple[int, bytes]]:
        """Run one control cycle; returns the frames to send this cycle."""
        n = self._lib.hexa_api_step(self._t, self._frames, self._max)
        return [(f.id, bytes(f.data[: f.len])) for f in self._frames[:n]]

    def reboot(self) -> None:
        self._lib.hexa_api_reboot(self._t)

    def set_bus_state(self, tec: int, rec: int, bus_off: bool = False) -> None:
        self._lib.hexa_api_set_bus_state(self._t, int(tec), int(rec), int(bool(bus_off)))

    def set_faults(self, **changes: Any) -> None:
        """Change fault-injection knobs (validated by FaultInjection, then by the C side)."""
        new = dataclasses.replace(self.faults, **changes)
        text = "\n".join(f"faults.{f.name} = {_text(getattr(new, f.name))}" for f in fields(new))
        err = ctypes.create_string_buffer(400)
        if self._lib.hexa_api_set_faults(self._t, text.encode(), err, 400):
            raise FirmwareConfigError(err.value.decode())
        self._faults = new

    # ---------------------------------------------------------------- state

    def info(self) -> _Info:
        """A snapshot of the C state (lockstep.h hexa_info_t)."""
        self._lib.hexa_api_info(self._t, ctypes.byref(self._info))
        return self._info

    def discretisation(self) -> tuple[float, ...]:
        """The plant's sub-step map (ii, iu, vi, vv, vu, vf, qi, qv, qu, qf), as plant._Discrete."""
        out = (ctypes.c_double * 10)()
        self._lib.hexa_api_discrete(self._t, ctypes.byref(out))
        return tuple(out)

    @property
    def faults(self) -> FaultInjection:
        """The fault-injection knobs now (reboot_at None once the reboot happened)."""
        if self._faults.reboot_at is not None and not self.info().has_reboot_at:
            self._faults = dataclasses.replace(self._faults, reboot_at=None)
        return self._faults

    @property
    def dt(self) -> float:
        return float(self.info().dt)

    @property
    def cycle(self) -> int:
        return int(self.info().cycle)

    @property
    def time(self) -> float:
        return float(self.info().time)

    @property
    def state(self) -> p.State:
        return p.State(self.info().state)

    @property
    def faults_word(self) -> p.Fault:
        return p.Fault(self.info().faults_word)

    @property
    def boot_count(self) -> int:
        return int(self.info().boot_count)

    @property
    def rejected(self) -> int:
        return int(self.info().rejected)

    @property
    def rejections(self) -> dict[str, int]:
        return dict(zip(REJECT_NAMES, self.info().rejections, strict=True))

    @property
    def accepted(self) -> dict[int, int]:
        return dict(zip(sorted(p.HOST_IDS), self.info().accepted, strict=True))

    @property
    def tec(self) -> int:
        return int(self.info().tec)

    @property
    def rec(self) -> int:
        return int(self.info().rec)

    @property
    def frames_received(self) -> int:
        return int(self.info().frames_received)

    @property
    def frames_sent(self) -> int:
        return int(self.info().frames_sent)

    @property
    def rx_dropped(self) -> int:
        return int(self.info().rx_dropped)

    @property
    def tx_dropped(self) -> int:
        return int(self.info().tx_dropped)

    @property
    def ignored_in_boot(self) -> int:
        return int(self.info().ignored_in_boot)

    @property
    def output(self) -> list[float]:
        return list(self.info().output)

    @property
    def applied(self) -> list[float]:
        return list(self.info().applied)

    @property
    def brake(self) -> bool:
        return bool(self.info().brake)

    @property
    def counts(self) -> list[int]:
        return list(self.info().counts)

    @property
    def velocity(self) -> list[float]:
        return list(self.info().velocity)

    def status(self) -> p.Status:
        """The status this cycle would report (counter not advanced)."""
        i = self.info()
        return p.Status(
            i.status_counter,
            p.State(i.state),
            p.Fault(i.faults_word),
            i.rejected & 0xFF,
            i.tec,
            i.rec,
            i.boot_count,
        )


# -------------------------------------------------------------------------------- CLI


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m hexa_hil_bridge.c_target --build [--force]`` or ``--write-config YAML OUT``."""
    ap = argparse.ArgumentParser(
        prog="python -m hexa_hil_bridge.c_target",
        description="Build the C target (shared library + hexa_target) or write its config file.",
    )
    ap.add_argument("--build", action="store_true", help="build (or find) it; print the paths")
    ap.add_argument("--force", action="store_true", help="with --build: compile again")
    ap.add_argument(
        "--write-config",
        nargs=2,
        metavar=("YAML", "OUT"),
        help="convert a target_sim YAML (or '-' for the defaults) into hexa_target's --config file",
    )
    args = ap.parse_args(argv)
    if not args.build and not args.write_config:
        ap.error("nothing to do: give --build and/or --write-config")
    try:
        if args.build:
            paths = build(force=args.force)
            print(f"library {paths.library}")
            print(f"executable {paths.executable}")
        if args.write_config:
            yaml_path, out = args.write_config
            cfg = TargetConfig() if yaml_path == "-" else TargetConfig.from_yaml(yaml_path)
            print(f"config {write_config(cfg, out)}")
    except (BuildError, ValueError, OSError) as exc:
        print(f"c_target: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
