"""The one exception root of the companion package and its few specific subclasses."""


class CompanionError(Exception):
    """Root of every error this package raises on purpose."""


class ConfigError(CompanionError):
    """A configuration file or value is invalid; the message names the file, the key and what is allowed."""


class LinkError(CompanionError):
    """A MAVLink transport could not be opened or has failed."""


class NmeaError(CompanionError):
    """An NMEA 0183 sentence is malformed or fails its checksum."""
