"""Read the daemon's configuration file: TOML text -> :func:`companion.config.parse_config`.

Apart from the configuration types so that importing those (as the core does) reads no file and pulls in no TOML.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import tomli_w

from companion.config import SECTIONS, CompanionConfig, overlay_config, parse_config
from companion.errors import ConfigError
from companion.params import to_table


def load_config(path: Path | str, base: CompanionConfig | None = None) -> CompanionConfig:
    """The configuration file ``path``; with ``base``, the keys it sets over ``base`` (the rest as in ``base``)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the configuration: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise ConfigError(f"{path}: not UTF-8 text (byte 0x{raw[exc.start]:02x} on line {line})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    except ValueError as exc:  # e.g. an integer beyond Python's digit limit for int()
        raise ConfigError(f"{path}: not a usable TOML document: {str(exc).splitlines()[0][:120]}") from None
    return parse_config(data, str(path)) if base is None else overlay_config(base, data, str(path))


def config_toml(config: CompanionConfig) -> str:
    """``config`` as a configuration file that loads it again (every key, the units users write)."""
    return tomli_w.dumps({name: to_table(getattr(config, name)) for name in SECTIONS})
