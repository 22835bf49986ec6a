# Simulated C2000 target (target_sim): plant, firmware and fault injection.
# Plain YAML read by hexa_hil_bridge.target_sim (TargetConfig.from_yaml), not ROS parameters:
# target_sim is a python-can program, not a node. Unknown keys are errors.
# These are the built-in defaults (a test checks that they agree with the code's defaults), but
# for mechanism.enabled: the code's default is false (the Python oracle), this file's true.
# Torques are joint side, about the ring axis (the `effort` of the CAN frames and ROS topics).

rate_hz: 500.0                 # control cycle [Hz] (protocol: 500 Hz)
initial_positions_deg: null    # six drive angles [deg], or null: home of the default geometry

plant:                         # per drive (all six alike); see hexa_hil_bridge/plant.py
  torque_constant: 0.05        # Kt [N·m/A] (= back-EMF constant Ke [V·s/rad])
  gear_ratio: 20.0             # N [-]: motor angle / drive angle
  rotor_inertia: 1.2e-5        # [kg·m²] motor rotor (reflected at the joint: N² · 1.2e-5 = 0.0048)
  load_inertia: 0.040          # [kg·m²] carriage + rods about the ring axis, joint side (without
                               #   the mechanism; with it, the chain's own inertia is used)
  viscous_friction: 0.05       # b [N·m·s/rad], joint side
  coulomb_friction: 0.06       # Fc [N·m], joint side, while sliding
  static_friction: 0.08        # Fs [N·m], breakaway at rest (>= Fc)
  current_limit: 10.0          # [A] peak -> joint torque limit N·Kt·I = 10 N·m
  current_loop_tau: 3.0e-4     # [s] first-order lag of the current loop (0 = ideal current source)
  winding_resistance: 0.8      # R [Ω]: with supply_voltage, limits current against back-EMF
  supply_voltage: 24.0         # [V] bridge voltage, or null: no voltage limit
  brake_torque: 20.0           # [N·m] holding brake (dry friction) engaged outside ENABLED
  counts_per_rev: 1048576      # encoder counts per revolution of the drive angle (2^20)
  velocity_filter_tau: 1.0e-3  # [s] first-order low-pass of the encoder-difference velocity
  substeps: 2                  # integration sub-steps per cycle (exact linear part; see plant.py)

mechanism:                     # the closed chain in the plant (docs/dynamics.md, "The plant")
  enabled: true                # true: the drives move carriages, rods, platform and payload under
                               #   gravity (the C plant); false: six independent drives, each with
                               #   plant.load_inertia (the Python oracle's model)
  geometry: null               # geometry YAML, or null: hexa_kinematics' config/geometry.yaml
  inertia: null                # inertia YAML, or null: hexa_kinematics' config/inertia.yaml
  payload_mass: 0.0            # [kg] what is really on the simulated platform
  payload_com: [0.0, 0.0, 0.0] # [m] its centre of mass in hexa_platform
  payload_inertia: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # [kg·m²] about it: ixx iyy izz ixy ixz iyz

firmware:                      # see hexa_hil_bridge/firmware.py
  boot_time: 0.1               # [s] BOOT -> IDLE
  heartbeat_timeout: 0.15      # [s] no heartbeat accepted -> HEARTBEAT_TIMEOUT
  command_timeout: 0.02        # [s] (10 cycles) no HOST_CMD_A and B while ENABLED -> COMMAND_TIMEOUT
  torque_limit: 12.0           # [N·m] a command beyond it is rejected (range); 10..12 N·m saturate
  counter_max_gap: 3           # a counter 1..3 ahead of the last accepted one is accepted
  error_window: 1.0            # [s] window of the error-burst faults ...
  crc_error_limit: 10          # ... more than this many bad CRCs in it -> CRC_ERRORS
  counter_error_limit: 10      # ... COUNTER_ERRORS
  range_error_limit: 10        # ... RANGE_ERRORS
  stall_torque: 8.0            # [N·m] AXIS_STUCK: |commanded torque| at least this ...
  stall_velocity: 0.05         # [rad/s] ... while the axis moves slower than this ...
  stall_time: 0.3              # [s] ... for this long
  encoder_max_speed: 100.0     # [rad/s] a larger encoder step between samples -> ENCODER_FAULT
  status_period: null          # [s] TARGET_STATUS period, null: the DBC's GenMsgCycleTime (40 ms)
  effort_period: null          # [s] TARGET_EFFORT period, null: from the DBC (40 ms)

faults:                        # fault injection (also command-line flags and TargetSim.set_faults)
  rx_drop: 0.0                 # fraction of received frames lost
  tx_drop: 0.0                 # fraction of sent frames lost
  tx_delay_cycles: 0           # sent frames leave N cycles late
  tx_bit_flip: 0.0             # fraction of sent frames with one flipped bit
  silent: false                # send nothing
  stuck_axis: null             # axis 0..5 that ignores torque (position frozen), or null
  dead_axis: null              # axis 0..5 whose motor gives no torque (a lost drive), or null
  encoder_noise_axis: null     # axis 0..5 whose encoder reading gets noise, or null ...
  encoder_noise_counts: 0      # ... uniform in ±counts
  reboot_at: null              # [s] one-shot firmware reboot at this firmware time, or null
  seed: 0                      # random seed of the injection
