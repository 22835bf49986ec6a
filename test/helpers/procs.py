"""Helpers for system tests that start processes: stop one by its PID, gracefully first."""

from hexa_kinematics.ros_main import stop_process as stop

__all__ = ["stop"]
