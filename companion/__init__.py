"""Companion-computer navigation, guidance and control for fixed-wing UAVs over MAVLink."""

__version__ = "0.1.0"
