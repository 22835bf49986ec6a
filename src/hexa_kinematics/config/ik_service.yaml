# ROS parameters of the ik_service node (installed to share/hexa_kinematics/config).
# Use: ros2 run hexa_kinematics ik_service --ros-args --params-file <this file>
# These are the node's built-in defaults; invalid values stop the node at start with a message
# naming the parameter and the rule.
ik_service:
  ros__parameters:
    geometry_file: ""          # geometry YAML; empty: the package's config/geometry.yaml
    control_rate: 500.0        # Hz: rate of /hexa/drive_setpoints (10..2000)
    fk_max_jump: 0.01          # m: an FK estimate further than this from the last one is a branch jump
    marker_rate: 10.0          # Hz: rate of /hexa/markers while subscribed (0: off)
    platform_pose_rate: 0.0    # Hz: most /hexa/platform_pose per second (0: one per drive state)
    diagnostics_period: 1.0    # s: period of /diagnostics
    linear_velocity: 0.05      # m/s: platform speed limit
    linear_acceleration: 0.5   # m/s^2
    linear_jerk: 10.0          # m/s^3
    angular_velocity: 0.5      # rad/s: platform angular speed limit
    angular_acceleration: 5.0  # rad/s^2
    angular_jerk: 100.0        # rad/s^3
    drive_velocity: 3.0        # rad/s: limit of every drive
    drive_acceleration: 40.0   # rad/s^2: limit of every drive
    hold_first_feedback: true  # until the first goal, hold the first measured pose, not home
    plan_in_subprocess: true   # plan goals in a worker process (not this process's GIL)
    confirm_arrival: true      # SUCCEEDED only when the measured pose is within the tolerance
    goal_position_tolerance: 0.0002         # m: measured within this of the target = reached
    goal_angle_tolerance: 0.00034906585039886593  # rad (0.02 deg)
    goal_settle_timeout: 2.0   # s after the last setpoint to get within the tolerance
    goal_feedback_timeout: 0.25  # s without a drive state while a goal runs: ABORTED
    goal_queue_size: 16        # goals waiting to be planned; a goal finding it full: "busy"
    max_path_poses: 20000      # poses in one path/trajectory goal, at most
    inertia_file: ""           # inertia YAML; empty: the package's config/inertia.yaml (its payload: the payload_* below)
    payload_mass: 0.0          # kg: the part on the platform (0: none; 0..1000); settable at run time
    payload_com: [0.0, 0.0, 0.0]  # m: the payload's centre of mass [x, y, z] in hexa_platform
    payload_inertia: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # kg·m²: [ixx, iyy, izz, ixy, ixz, iyz] about its centre of mass
    torque_stretch: false      # a goal too hard for the drive torques is slowed until it fits (false: REJECTED)
