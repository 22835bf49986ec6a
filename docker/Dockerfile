# hexa on the official ROS 2 Jazzy image (Ubuntu 24.04): the workspace built with colcon.
# Build context: the repository root.
#   docker build -f docker/Dockerfile -t hexa:jazzy .
# Never built where it was written (no Docker engine on that machine): see docker/README.md.
FROM ros:jazzy

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
ENV DEBIAN_FRONTEND=noninteractive

# What the package.xml files need beyond ros:jazzy (ros-base: rclpy, launch, launch_ros, the ros2
# CLI, colcon, rosidl generators): Python libraries from Ubuntu, the message packages, CAN tools
# (candump, cansend, ip) for debugging.
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
        build-essential \
        python3-dev \
        python3-pip \
        python3-numpy \
        python3-cffi \
        python3-scipy \
        python3-yaml \
        python3-matplotlib \
        python3-can \
        python3-zstandard \
        python3-lz4 \
        ros-jazzy-common-interfaces \
        can-utils \
        iproute2 \
    && rm -rf /var/lib/apt/lists/*

# cantools (DBC codec) and mcap (recording, replay) are no Ubuntu packages: from PyPI, with the
# versions of requirements.txt. Ubuntu 24.04's Python is "externally managed" (PEP 668).
RUN python3 -m pip install --no-cache-dir --break-system-packages \
        cantools==45.1.0 \
        mcap==1.6.0

WORKDIR /hexa_ws
COPY colcon.meta ./
COPY src/ src/
RUN source /opt/ros/jazzy/setup.bash \
    && colcon build --base-paths src --event-handlers console_cohesion+ \
    && rm -rf build log

# The simulated target's C firmware (hexa_target), built once into the image (c_target.py's
# cache folder), so that target_sim starts at once.
ENV HEXA_CACHE_DIR=/opt/hexa/cache
RUN source /opt/ros/jazzy/setup.bash && source install/setup.bash \
    && python3 -m hexa_hil_bridge.c_target --build

COPY docker/entrypoint.sh /hexa_entrypoint.sh
RUN chmod 755 /hexa_entrypoint.sh

# DDS stays on this host (host networking in compose.yaml); set ROS_DOMAIN_ID per deployment.
ENV ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

ENTRYPOINT ["/hexa_entrypoint.sh"]
# The simulated HIL setup: target_sim and the suite over the host's vcan0 (network_mode host).
CMD ["ros2", "launch", "hexa_bringup", "hexa_sim.launch.py"]
