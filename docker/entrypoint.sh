#!/bin/bash
# Entrypoint of the hexa image: ROS 2 Jazzy and the hexa workspace in the environment, then CMD.
set -e
# shellcheck disable=SC1091
source /opt/ros/jazzy/setup.bash
# shellcheck disable=SC1091
source /hexa_ws/install/setup.bash
exec "$@"
