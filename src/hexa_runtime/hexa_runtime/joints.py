"""The six drives: their names and their order on the ring (no other dependency, so that the
geometry, the IK and every package can share them)."""

from __future__ import annotations

#: Drive order everywhere (JointState names, arrays of six): A1, B1, A2, B2, A3, B3.
JOINT_NAMES: tuple[str, ...] = (
    "drive_a1",
    "drive_b1",
    "drive_a2",
    "drive_b2",
    "drive_a3",
    "drive_b3",
)

#: Cyclic order of the carriages on the ring, counter-clockwise, as drive indices:
#: B1, A3, B2, A1, B3, A2 (home azimuths 0, 60, 120, 180, 240, 300 degrees).
CYCLIC_ORDER: tuple[int, ...] = (1, 4, 3, 0, 5, 2)
