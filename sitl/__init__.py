"""Software-in-the-loop simulator: plays the flight controller and the aircraft over real MAVLink sockets."""
