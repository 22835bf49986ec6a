# The simulated HIL setup in two containers: target_sim (the simulated C2000 board) and the suite
# (hil_bridge, controller, ik_service), talking CAN over the host's vcan0. See README.md here.
#
# On the host first (root): sudo modprobe vcan can_raw
#                           sudo ip link add dev vcan0 type vcan && sudo ip link set up vcan0
# Then, from this folder:    docker compose up --build
#
# Capabilities: none. A CAN_RAW socket on an existing interface needs no privilege; the
# containers share the host's network namespace (network_mode: host), which is where vcan0 is.
# NET_ADMIN would only be needed to create or configure interfaces from inside a container, and
# even then the vcan module must be loaded on the host (containers cannot load kernel modules).
name: hexa

x-hexa: &hexa
  image: hexa:jazzy
  build:
    context: ..
    dockerfile: docker/Dockerfile
  network_mode: host
  init: true
  stop_signal: SIGINT   # ros2 run / ros2 launch pass Ctrl-C on: the nodes shut down cleanly
  environment:
    ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-73}
    ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST

services:
  target_sim:
    <<: *hexa
    command:
      - ros2
      - run
      - hexa_hil_bridge
      - target_sim
      - --interface
      - socketcan
      - --channel
      - ${CAN_CHANNEL:-vcan0}
      - --config
      - /hexa_ws/install/hexa_hil_bridge/share/hexa_hil_bridge/config/target_sim.yaml

  suite:
    <<: *hexa
    depends_on:
      - target_sim
    # Fast DDS uses shared memory between processes it thinks are on one host; with host
    # networking that includes ROS nodes on the host, so share the host's IPC namespace too.
    ipc: host
    volumes:
      - ./bags:/hexa_ws/bags
    command:
      - ros2
      - launch
      - hexa_bringup
      - hexa_sim.launch.py
      - target_sim:=false
      - channel:=${CAN_CHANNEL:-vcan0}
      - record:=${RECORD:-false}
      - record_path:=/hexa_ws/bags
