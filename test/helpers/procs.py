"""Helpers for system tests that start processes: stop one by its PID, gracefully first."""

from hexa_runtime.ros_main import stop_process as stop

__all__ = ["stop"]
