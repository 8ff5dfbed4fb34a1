"""Read the daemon's configuration file: TOML text -> :func:`companion.config.parse_config`.

Apart from the configuration types so that importing those (as the core does) reads no file and pulls in no TOML.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from companion.config import CompanionConfig, parse_config
from companion.errors import ConfigError


def load_config(path: Path | str) -> CompanionConfig:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the configuration: {exc.strerror}") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from exc
    return parse_config(data, str(path))
