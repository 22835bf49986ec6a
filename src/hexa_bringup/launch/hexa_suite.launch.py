"""The hexa suite on a CAN bus, without a target: hil_bridge, controller, ik_service (+ recorder).

    ros2 launch hexa_bringup hexa_suite.launch.py channel:=vcan0 [record:=true] ...

hexa_sim.launch.py (with target_sim on vcan0) and hexa_hardware.launch.py (the real board on
can0) include this file. Each node gets its package's parameter file from share/<pkg>/config
(override with bridge_params:=, controller_params:=, ik_params:=); the bus and recording
arguments below go on top of it (and the recordings' metadata names controller_params, the
controller's file). hil_bridge is a lifecycle node that configures and activates
itself (its ``autostart`` parameter), so no lifecycle manager is needed. Calling
/hexa/controller/enable then resets and enables the bridge and the target (``manage_bridge``).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def _config(package: str, name: str) -> str:
    return os.path.join(get_package_share_directory(package), "config", name)


def _typed(argument: str, value_type: type) -> ParameterValue:
    return ParameterValue(LaunchConfiguration(argument), value_type=value_type)


def generate_launch_description() -> LaunchDescription:
    arguments = [
        (
            "interface",
            "socketcan",
            "python-can interface of hil_bridge (socketcan; `virtual` "
            "buses exist inside one process only, so they cannot reach a separate target)",
        ),
        ("channel", "vcan0", "CAN channel: the network interface (vcan0, can0)"),
        ("bitrate", "1000000", "bit/s, for interfaces that set it (socketcan: from ip link)"),
        (
            "ik_service",
            "true",
            "start ik_service (false: hold the measured position, e.g. on "
            "first power-on; the controller then holds where the drives are)",
        ),
        ("record", "false", "start the recorder: the suite's topics into MCAP under record_path"),
        ("record_can", "false", "hil_bridge writes every CAN frame into MCAP under record_path"),
        ("record_path", "bags", "directory of the MCAP recordings"),
        (
            "bridge_params",
            _config("hexa_hil_bridge", "hexa_hil_bridge.yaml"),
            "parameter file of hil_bridge",
        ),
        (
            "controller_params",
            _config("hexa_controller", "controller.yaml"),
            "parameter file of controller (gains, limits, supervision)",
        ),
        (
            "ik_params",
            _config("hexa_kinematics", "ik_service.yaml"),
            "parameter file of ik_service (rates, motion limits, geometry_file)",
        ),
    ]
    declared = [
        DeclareLaunchArgument(name, default_value=default, description=description)
        for name, default, description in arguments
    ]
    hil_bridge = Node(
        package="hexa_hil_bridge",
        executable="hil_bridge",
        name="hil_bridge",
        output="screen",
        parameters=[
            LaunchConfiguration("bridge_params"),
            {
                "interface": _typed("interface", str),
                "channel": _typed("channel", str),
                "bitrate": _typed("bitrate", int),
                "record": _typed("record_can", bool),
                "record_path": _typed("record_path", str),
                # the recording's metadata names the gains the controller runs with
                "controller_config": _typed("controller_params", str),
                "autostart": True,
            },
        ],
    )
    controller = Node(
        package="hexa_controller",
        executable="controller",
        name="controller",
        output="screen",
        parameters=[LaunchConfiguration("controller_params"), {"manage_bridge": True}],
    )
    ik_service = Node(
        package="hexa_kinematics",
        executable="ik_service",
        name="ik_service",
        output="screen",
        parameters=[LaunchConfiguration("ik_params")],
        condition=IfCondition(LaunchConfiguration("ik_service")),
    )
    recorder = Node(
        package="hexa_recording",
        executable="recorder",
        name="recorder",
        output="screen",
        parameters=[
            {
                "path": _typed("record_path", str),
                "controller_config": _typed("controller_params", str),
            }
        ],
        condition=IfCondition(LaunchConfiguration("record")),
    )
    return LaunchDescription([*declared, hil_bridge, controller, ik_service, recorder])
