# ROS parameters of the hexa_hil_bridge nodes (installed to share/hexa_hil_bridge/config).
# Use: ros2 run hexa_hil_bridge hil_bridge --ros-args --params-file <this file>
# Each value here is the node's built-in default; descriptions are also on the parameters
# themselves (ros2 param describe /hil_bridge <name>).
hil_bridge:
  ros__parameters:
    interface: socketcan      # python-can interface: socketcan, virtual, or any python-can name
    channel: vcan0            # CAN channel (socketcan: the network interface, e.g. vcan0 or can0)
    bitrate: 1000000          # bit/s, for interfaces that set it (socketcan takes it from ip link)
    fd: false                 # open the bus in CAN FD mode (the protocol itself is classic CAN)
    cycle_rate: 500.0         # Hz: rate of the command frames and of the link supervision
    heartbeat_period: 0.02    # s: host heartbeat period (also sent at once on a mode change)
    command_timeout: 0.05     # s: an effort command older than this is not sent
    silent_cycles: 5          # cycles without any target frame before TARGET_SILENT
    malformed_limit: 20       # malformed frames within 1 s before MALFORMED_BURST
    max_effort: 30.0          # N·m: a command beyond this is rejected (the target has its own limit)
    publish_can_frames: false # publish every frame on /hexa/can/rx and /hexa/can/tx
    record: false             # write every CAN frame sent and received into MCAP (CanFrame)
    record_path: bags         # directory of the CAN recording
    record_max_bytes: 0       # rotate the recording file at this size (0: never)
    record_max_seconds: 0.0   # rotate the recording file after this long (0: never)
    geometry_file: ""         # geometry YAML for the recording's metadata (empty: hexa_kinematics')
    controller_config: ""     # controller parameter file for the metadata (empty: installed)
    diagnostics_period: 1.0   # s: period of /diagnostics
    realtime_priority: 50     # SCHED_FIFO priority of the cycle thread where permitted (0: normal)
    autostart: true           # configure and activate at start (no lifecycle manager needed)
