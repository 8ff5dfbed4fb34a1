"""The aircraft as the simulator flies it: surfaces and throttle in, a frozen truth record out.

A plant is anything with the :class:`Plant` shape: the point mass (``point_mass.py``) now; the 6-DOF and JSBSim
plants of later issues take the very same :class:`Surfaces` as real moments. Plants know nothing of MAVLink, the
flight controller or the sensors; they read no clock but the ``dt`` they are stepped by.
"""

from __future__ import annotations

from sitl.plant.base import Plant, Surfaces, Truth

__all__ = ["Plant", "Surfaces", "Truth"]
