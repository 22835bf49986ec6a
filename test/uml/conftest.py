"""test/uml: tests that need a real SocketCAN vcan0 (inside User-Mode Linux here).

On a machine without vcan0 they are skipped. With HEXA_REQUIRE_VCAN=1 (set by `make test` when it
runs them inside UML) a missing vcan0 is an error instead, so they cannot silently not run.
"""

import os
from pathlib import Path

import pytest

HAVE_VCAN = (Path("/sys/class/net") / "vcan0").exists()


def pytest_collection_modifyitems(config, items):  # type: ignore[no-untyped-def]
    if HAVE_VCAN:
        return
    if os.environ.get("HEXA_REQUIRE_VCAN") == "1":
        raise pytest.UsageError("HEXA_REQUIRE_VCAN=1 but there is no vcan0: the tests cannot run")
    skip = pytest.mark.skip(reason="needs a SocketCAN vcan0: `make test-uml` runs these in UML")
    here = Path(__file__).resolve().parent
    for item in items:
        if here in Path(str(item.fspath)).resolve().parents:
            item.add_marker(skip)
