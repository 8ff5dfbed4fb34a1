"""The MAVLink edge: the only package that imports pymavlink. Nothing outside it sees a raw MAVLink message."""
