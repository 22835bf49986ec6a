"""Simulated HIL setup: target_sim and the suite (hexa_suite.launch.py) over SocketCAN.

    sudo modprobe vcan && sudo ip link add dev vcan0 type vcan && sudo ip link set up vcan0
    ros2 launch hexa_bringup hexa_sim.launch.py [channel:=vcan0] [record:=true] ...

target_sim (the simulated C2000 board) and hil_bridge are separate processes, so they need a bus
that crosses processes: SocketCAN (vcan0 by default). A python-can ``virtual`` bus exists inside
one process only; for that, use the all-in-one runner (all_in_one) instead. target_sim is a plain
python-can program with command-line options, not a ROS node, so it runs as a process (no
--ros-args); target_sim:=false leaves it out (docker/compose.yaml runs it in its own container).
Every argument of hexa_suite.launch.py (ik_service, record, record_can, record_path,
bridge_params, controller_params, ik_params, bitrate) can be given here too.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, IncludeLaunchDescription
from launch.conditions import IfCondition
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration
from launch_ros.substitutions import ExecutableInPackage


def generate_launch_description() -> LaunchDescription:
    bridge_share = get_package_share_directory("hexa_hil_bridge")
    suite = os.path.join(
        get_package_share_directory("hexa_bringup"), "launch", "hexa_suite.launch.py"
    )
    interface = LaunchConfiguration("interface")
    channel = LaunchConfiguration("channel")
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "interface",
                default_value="socketcan",
                description="python-can interface of target_sim and hil_bridge (not `virtual`: "
                "it does not cross processes)",
            ),
            DeclareLaunchArgument(
                "channel", default_value="vcan0", description="CAN channel (a vcan interface)"
            ),
            DeclareLaunchArgument(
                "target_sim",
                default_value="true",
                description="start target_sim (false: another process or machine plays it)",
            ),
            DeclareLaunchArgument(
                "target_config",
                default_value=os.path.join(bridge_share, "config", "target_sim.yaml"),
                description="target_sim YAML: plant, firmware and fault injection",
            ),
            ExecuteProcess(
                cmd=[
                    ExecutableInPackage(executable="target_sim", package="hexa_hil_bridge"),
                    "--interface",
                    interface,
                    "--channel",
                    channel,
                    "--config",
                    LaunchConfiguration("target_config"),
                ],
                name="target_sim",
                output="screen",
                condition=IfCondition(LaunchConfiguration("target_sim")),
            ),
            IncludeLaunchDescription(
                PythonLaunchDescriptionSource(suite),
                launch_arguments={"interface": interface, "channel": channel}.items(),
            ),
        ]
    )
