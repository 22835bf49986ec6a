"""Bring-up of the hexa suite: the all-in-one runner, the demo scenario and launch files."""

__version__ = "0.1.0"
