"""Trajectory/setpoint controller of the hexa 6-DOF parallel mechanism.

Skeleton: the nodes come with later issues.
"""

__version__ = "0.1.0"
