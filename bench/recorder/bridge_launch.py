"""Run test/helpers/bridge_with_sim.py with extra ROS arguments for its node.

::

    python -m bench.recorder.bridge_launch HELPER [ROS_ARG ...] -- [HELPER_ARG ...]

The helper takes no ROS arguments of its own: ``rclpy.init`` is given them here, and the node's
parameter_overrides keep theirs.
"""

from __future__ import annotations

import runpy
import sys
from typing import Any

import rclpy


def main(argv: list[str]) -> None:
    if not argv or "--" not in argv:
        raise SystemExit("usage: bridge_launch HELPER [ROS_ARG ...] -- [HELPER_ARG ...]")
    cut = argv.index("--")
    helper, ros, rest = argv[0], argv[1:cut], argv[cut + 1 :]
    init = rclpy.init

    def init_with_args(*a: Any, **k: Any) -> None:
        k["args"] = [helper, "--ros-args", *ros]
        init(*a, **k)

    rclpy.init = init_with_args
    sys.argv = [helper, *rest]
    runpy.run_path(helper, run_name="__main__")


if __name__ == "__main__":
    main(sys.argv[1:])
