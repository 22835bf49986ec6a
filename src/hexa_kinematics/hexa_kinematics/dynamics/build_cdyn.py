"""cffi (API mode) build of the compiled inverse dynamics: ``hexa_dynamics.c`` as
``hexa_kinematics.dynamics._cdyn``. setup.py runs it through ``cffi_modules``; by hand:
``python hexa_kinematics/dynamics/build_cdyn.py`` (from the package folder) builds it in place."""

from __future__ import annotations

from pathlib import Path

from cffi import FFI

HERE = Path(__file__).resolve().parent

ffibuilder = FFI()
# The declarations are the header's own (without its preprocessor lines): one source.
ffibuilder.cdef(
    "\n".join(
        line for line in (HERE / "hexa_dynamics.h").read_text().splitlines()
        if not line.lstrip().startswith("#")
    )
)
ffibuilder.set_source(
    "hexa_kinematics.dynamics._cdyn",
    '#include "hexa_dynamics.h"',
    sources=[str(HERE / "hexa_dynamics.c")],
    include_dirs=[str(HERE)],
    # No fused multiply-add: the C results follow the Python reference's rounding.
    extra_compile_args=[
        "-O3", "-std=c99", "-fno-math-errno", "-fno-trapping-math", "-ffp-contract=off", "-Wall",
        "-Wextra",
    ],
)

if __name__ == "__main__":
    import os

    os.chdir(HERE.parent.parent)
    ffibuilder.compile(verbose=True)
