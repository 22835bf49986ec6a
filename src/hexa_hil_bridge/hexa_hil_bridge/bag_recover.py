"""Moved to :mod:`hexa_recording.bag_recover`; this keeps the old name working
(``python -m hexa_hil_bridge.bag_recover``, imports from it)."""

import sys

from hexa_recording.bag_recover import *  # noqa: F403
from hexa_recording.bag_recover import main

if __name__ == "__main__":
    sys.exit(main())
