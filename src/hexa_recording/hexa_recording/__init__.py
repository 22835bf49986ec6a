"""Recording and replay for hexa (ROS-free cores, thin nodes).

- :mod:`~hexa_recording.mcap_writer`: the rosbag2-compatible MCAP writer (never overwrites, splits,
  recovers an unfinished file it finds); :mod:`~hexa_recording.bag_format` the rosbag2 metadata;
  :mod:`~hexa_recording.bag_recover` rewrites a truncated bag into a complete one (``recover``).
- :mod:`~hexa_recording.recorder_node`: the topic ``recorder`` node.
- :mod:`~hexa_recording.can_record`: CAN frames into MCAP (the bridge's own recording and the
  CAN tap, ``hexa_hil_bridge.can_tap``, use it).
- :mod:`~hexa_recording.run_metadata`: the geometry and controller gains every bag carries.
- :mod:`~hexa_recording.replay` (reading and scheduling) and :mod:`~hexa_recording.replay_node`
  (the ``replay`` node).
- :mod:`~hexa_recording.bag_read`: a bag read back and decoded (``regress`` and the demo use it);
  :mod:`~hexa_recording.analysis`: tracking and pose-error figures from a topic bag.
"""

from .errors import RecordingError

__version__ = "0.1.0"
__all__ = ["RecordingError", "__version__"]
