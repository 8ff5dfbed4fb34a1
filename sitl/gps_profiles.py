"""Named GPS error profiles: documented sets of ``[sensors.gps]`` values (sitl.sensors.GpsParams).

``ublox-m8-open-sky``: a u-blox M8-class receiver under open sky. The horizontal sigma is the M8 data sheet's
2.5 m CEP (GPS) over 1.1774 (a circular Gaussian's CEP in sigmas), 2.12 m per axis; the vertical keeps our defaults'
ratio (0.8 / 0.5); the correlation time is fitted to seed 1's 50 closed walks (table 3.4: 2.768 m mean final error
after 5 min): 1320 s (studies/seed1_gps.py, docs/seed1.md). In a scenario file::

    [sensors.gps]
    h_sigma_m = 2.12
    v_sigma_m = 3.40
    tau_s = 1320.0
"""

from __future__ import annotations

from sitl.sensors import GpsParams

UBLOX_M8_OPEN_SKY = GpsParams(h_sigma_m=2.12, v_sigma_m=3.40, tau_s=1320.0)

PROFILES: dict[str, GpsParams] = {"ublox-m8-open-sky": UBLOX_M8_OPEN_SKY}
