"""Real-board setup: the suite (hexa_suite.launch.py) on the C2000 board's CAN bus, no target_sim.

    sudo ip link set can0 up type can bitrate 1000000 restart-ms 100
    ros2 launch hexa_bringup hexa_hardware.launch.py [channel:=can0] [controller_params:=...]

See docs/hardware.md (bus set-up, wiring, first power-on). Every argument of
hexa_suite.launch.py (ik_service, record, record_can, record_path, bridge_params,
controller_params, ik_params) can be given here too; for the first power-on pass a controller
parameter file with low gains as controller_params, and ik_service:=false to hold the drives
where they are.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration


def generate_launch_description() -> LaunchDescription:
    suite = os.path.join(
        get_package_share_directory("hexa_bringup"), "launch", "hexa_suite.launch.py"
    )
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "interface",
                default_value="socketcan",
                description="python-can interface (socketcan; others, e.g. pcan, take bitrate)",
            ),
            DeclareLaunchArgument(
                "channel", default_value="can0", description="CAN channel of the board's bus"
            ),
            DeclareLaunchArgument(
                "bitrate",
                default_value="1000000",
                description="bit/s for interfaces that set it (socketcan: set with ip link)",
            ),
            IncludeLaunchDescription(
                PythonLaunchDescriptionSource(suite),
                launch_arguments={
                    "interface": LaunchConfiguration("interface"),
                    "channel": LaunchConfiguration("channel"),
                    "bitrate": LaunchConfiguration("bitrate"),
                }.items(),
            ),
        ]
    )
