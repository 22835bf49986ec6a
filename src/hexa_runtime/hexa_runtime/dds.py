"""DDS on this machine only, by default: every hexa entry point calls :func:`use_loopback`
before ``rclpy.init``.

``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` limits discovery, not binding: with rmw_fastrtps
(Fast DDS 2.14, the PyPI wheels) a node then still has UDP sockets on 0.0.0.0 and on the host's
external address. The Fast DDS profile ``fastdds_loopback.xml`` (next to this module) allows the
loopback interface only (UDP with an interface whitelist of 127.0.0.1, plus shared memory), and
its discovery is multicast on ``lo``. The discovery range is then ``SYSTEM_DEFAULT``, so that
the profile rules: with ``LOCALHOST`` rmw_fastrtps opens its unicast send sockets on every
interface again, whitelist or not (both measured; docs/interfaces.md).

``HEXA_DDS=network`` (for a real multi-machine setup) leaves DDS as the environment has it; a
``FASTRTPS_DEFAULT_PROFILES_FILE`` of the user's own is never replaced.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

#: the Fast DDS profile that keeps every socket on the loopback interface
PROFILE = Path(__file__).resolve().parent / "fastdds_loopback.xml"


def use_loopback(environ: MutableMapping[str, str] | None = None) -> bool:
    """Put this process (and the processes it starts) on the loopback profile, unless
    ``HEXA_DDS=network`` or the user chose a profile of their own. Returns True if it did.

    :raises ValueError: ``HEXA_DDS`` is neither ``loopback`` (the default) nor ``network``.
    """
    env = os.environ if environ is None else environ
    mode = env.get("HEXA_DDS", "loopback") or "loopback"
    if mode not in ("loopback", "network"):
        raise ValueError(f"HEXA_DDS must be 'loopback' or 'network', got {mode!r}")
    if mode == "network":
        return False
    own = env.get("FASTRTPS_DEFAULT_PROFILES_FILE", "")
    # ours, wherever it was found (tools/env.sh names the source tree's copy, an install has its
    # own): anything else is the user's profile, and the user's choice
    if own and Path(own).name != PROFILE.name:
        return False
    rmw = env.get("RMW_IMPLEMENTATION", "") or "rmw_fastrtps_cpp"
    if not rmw.startswith("rmw_fastrtps"):
        # the profile is Fast DDS's; another RMW keeps the LOCALHOST discovery range
        if env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "") in ("", "SUBNET", "SYSTEM_DEFAULT"):
            env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        return False
    if not own:
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(PROFILE)
    if env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "") != "OFF":
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT"
    env.pop("ROS_LOCALHOST_ONLY", None)  # it would override the range
    return True
