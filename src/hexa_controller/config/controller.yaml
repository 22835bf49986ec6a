# Parameters of the hexa controller (node `controller`; the ROS-free core reads the same file with
# hexa_controller.config.ControllerConfig.from_yaml). Installed to share/hexa_controller/config.
# Use: ros2 run hexa_controller controller --ros-args --params-file <this file>
# These are the built-in defaults (ControllerConfig()); unknown keys are errors.
# Per-axis keys take one number (all six drives) or a list of six in drive order
# drive_a1, drive_b1, drive_a2, drive_b2, drive_a3, drive_b3.
# Units: rad, rad/s, rad/s², N·m (joint torque, the `effort` of /hexa/drive_commands), s.
# Gains tuned for target_sim's default drive (J = 0.0448 kg·m², b = 0.05 N·m·s/rad): see
# docs/control.md for the method.
#
# Control law per drive:  u = kp·e + ki·∫e + kd·(−dq/dt filtered) + kv·v_sp + ka·a_sp
#                             + friction_ff·sat(v_sp / friction_ff_band),   e = q_sp − q
#   with effort feedforward (setpoints carrying efforts): ka·a_sp becomes
#                             (ka − ff_inertia)·a_sp + τ_sp   (τ_sp: the setpoint's effort)
controller:
  ros__parameters:
    # ---- per-axis loop gains and limits
    kp: 165.0                  # N·m/rad: proportional gain on the position error
    ki: 190.0                  # N·m/(rad·s): integral gain on the position error
    kd: 4.65                   # N·m·s/rad: derivative gain, on the measured rate (not the error)
    kv: 4.70                   # N·m·s/rad: velocity feedforward; kd + viscous friction b
    ka: 0.0378                 # kg·m² (N·m per rad/s²): acceleration feedforward; J − kd·1.5 ms
    friction_ff: 0.06          # N·m: Coulomb friction feedforward, times the sign of v_sp
    friction_ff_band: 0.003    # rad/s: |v_sp| at which the Coulomb term reaches full size (> 0)
    derivative_tau: 0.0005     # s: time constant of the derivative's first-order filter (0: none)
    effort_limit: 9.0          # N·m: output saturation (drive saturates at 10, target rejects > 12)
    slew_limit: 3000.0         # N·m/s: rate limit of the output (6 N·m per 2 ms cycle)
    integrator_limit: 2.0      # N·m: bound of the integral term ki·∫e (clamping anti-windup)
    ff_inertia: 0.0448         # kg·m²: the drive inertia in ka; taken out of ka under effort
                               # feedforward (the setpoints' efforts carry the whole mechanism's)
    # ---- loop
    derivative_source: velocity  # "velocity": the drive's measured velocity (jitter-free);
                                 # "position": backward difference of the position over dt
    rate_hz: 500.0             # Hz: loop rate of the node (1000 works; feedback comes at 500)
    # ---- supervision
    enable_max_following_error: 0.01  # rad: |setpoint − position| allowed on every axis to enable
    max_following_error: 0.2   # rad: a larger |setpoint − position| while enabled is a FAULT
    max_setpoint_step: 0.15    # rad: a larger setpoint change in one cycle is a FAULT
    feedback_max_age: 0.020    # s: drive states older than this are stale (DDS hops jitter by ms)
    feedback_stale_cycles: 15  # consecutive cycles of stale feedback while enabled: FAULT
    setpoint_max_age: 0.05     # s: older setpoints are dropped: hold the last setpoint, v = a = 0
    enable_timeout: 0.5        # s: ENABLING without fresh feedback for this long gives up
    latency_compensation: false # predict feedback and setpoint forward by their age (q + v·age)
    align_setpoint: true        # error against the setpoint at the feedback's stamp (q_sp + v_sp·s,
                                # s = state stamp − setpoint stamp, within ±setpoint_max_age)
    setpoint_acceleration_from_velocity: true  # a_sp = Δv/Δstamp of consecutive setpoints (ka acts)
    effort_feedforward: true    # add the setpoints' efforts (N·m, the inverse dynamics of the
                                # motion, from ik_service) as torque feedforward
