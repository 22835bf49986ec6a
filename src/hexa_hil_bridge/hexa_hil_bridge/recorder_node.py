"""Moved to :mod:`hexa_recording.recorder_node`; this keeps the old name working
(``python -m hexa_hil_bridge.recorder_node``, imports from it)."""

import sys

from hexa_recording.recorder_node import *  # noqa: F403
from hexa_recording.recorder_node import main

if __name__ == "__main__":
    sys.exit(main())
