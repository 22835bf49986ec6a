"""System tests: make test/helpers importable (``from procs import stop``), and keep DDS on the
loopback interface for this process and every process a test starts (hexa_runtime.dds)."""

import sys
from pathlib import Path

from hexa_runtime.dds import use_loopback

HELPERS = str(Path(__file__).resolve().parent / "helpers")
if HELPERS not in sys.path:
    sys.path.insert(0, HELPERS)
use_loopback()
