# Inertial description of the hexa mechanism (docs/dynamics.md): the table-top default.
# SI units: kg, m, kg·m², N·m, m/s². Loaded by hexa_kinematics.dynamics.Inertia.from_yaml();
# unknown or missing keys are errors. Inertia tensors are [ixx, iyy, izz, ixy, ixz, iyz] about the
# body's centre of mass, in the body's frame (the platform's and the payload's: hexa_platform).

gravity: [0.0, 0.0, -9.81]       # [m/s²] in hexa_base

drive:                           # the same for all six drives; torques at the drive (ring) side
  gear_ratio: 20.0               # N [-]: motor angle / drive angle
  torque_constant: 0.05          # Kt [N·m/A], motor side
  rotor_inertia: 1.2e-5          # [kg·m²] motor rotor; reflected at the drive: N² · 1.2e-5 = 0.0048
  torque_limit_continuous: 4.0   # [N·m] drive side: what a drive may hold indefinitely
  torque_limit_peak: 10.0        # [N·m] drive side: N · Kt · 10 A peak current

carriage:                        # each of the six: a point mass on the ring (radius R)
  mass: 0.35                     # [kg]

rod:                             # each of the six: a line mass between its two joint centres
  mass: 0.04                     # [kg]
  com: 0.175                     # [m] from the carriage joint along the rod (uniform: l / 2)
  inertia: 4.083e-4              # [kg·m²] about the centre of mass, across the rod (uniform:
                                 #   m l² / 12); about the rod's own axis it is zero

platform:                        # the moving triangle, in hexa_platform
  mass: 0.50                     # [kg]
  com: [0.0, 0.0, 0.004]         # [m]
  inertia: [8.4e-4, 8.4e-4, 1.667e-3, 0.0, 0.0, 0.0]   # [kg·m²] plate of side 0.20 m

payload:                         # fixed to the platform (a ROS parameter of ik_service overrides it)
  mass: 0.0                      # [kg]; 0: no payload
  com: [0.0, 0.0, 0.0]           # [m] in hexa_platform
  inertia: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
