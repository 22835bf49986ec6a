# Geometry of the hexa mechanism (docs/mechanism.md): the table-top default.
# Lengths in metres; angles in degrees in this file (radians everywhere in code and on ROS topics).
# Loaded by hexa_kinematics.Geometry.from_yaml(); unknown or missing keys are errors.

ring_radius: 0.25            # R [m]: radius of the ring the six carriages run on (base plane z = 0)
rod_length: 0.35             # l [m]: length of every rod, joint centre to joint centre
platform_side: 0.20          # a [m]: side of the equilateral platform triangle C1 C2 C3
min_carriage_gap_deg: 15.0   # [deg]: smallest angle between neighbouring carriages (they cannot pass)
joint_cone_limit_deg: 80.0   # [deg] or null: largest angle between a rod and its spherical joint's
                             #   axis (vertical at a carriage, platform normal at a vertex)
drive_limits_deg: null       # null, or six [min, max] pairs (drive_a1..drive_b3) of absolute,
                             #   unwrapped drive travel in degrees
