"""Software-in-the-loop simulator: plays the flight controller and the aircraft against the companion, over real
MAVLink sockets or in process. Rooms: ``plant/``, ``sensors.py``, ``faults.py``, ``fc/``, ``run/``
(docs/architecture.md)."""
