"""Bad configuration is refused with one line naming the file, the key, the value and what is allowed."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.config import load_config, parse_config
from companion.errors import ConfigError
from companion.params import document


def test_defaults_are_valid() -> None:
    cfg = parse_config({})
    assert cfg.control.profile == "arduplane"
    assert cfg.control.setpoint_rate_hz == 25.0
    assert cfg.link.component_id == 191


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"hold": {"headin_deg": 3}}, "c.toml: unknown key hold.headin_deg; known keys in [hold]: airspeed_mps"),
        ({"hold": {"heading_deg": "east"}}, "c.toml: hold.heading_deg = 'east': not a number; allowed: a number"),
        ({"control": {"profile": "inav"}}, "control.profile = 'inav': not a known choice; allowed: one of"),
        ({"control": {"setpoint_rate_hz": 5}}, "control.setpoint_rate_hz = 5.0: below the minimum; allowed: a "
                                               "number in [10, 100] (Hz)"),
        ({"link": {"baud": True}}, "link.baud = True: not an integer"),
        ({"link": {"loss_timeout_s": float("nan")}}, "link.loss_timeout_s = nan: not finite"),
        ({"streams": {"attitude": 1000}}, "streams.attitude = 1000.0: above the maximum"),
        ({"stream": {}}, "unknown section [stream]"),
        ({"hold": 3}, "[hold] must be a table"),
    ],
)
def test_bad_values_are_named(data: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_config(data, "c.toml")
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_file_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[link\nurl=1")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)
    good = tmp_path / "good.toml"
    good.write_text('[link]\nurl = "tcp:127.0.0.1:5760"\n[hold]\nheading_deg = 270\n')
    cfg = load_config(good)
    assert cfg.link.url == "tcp:127.0.0.1:5760"
    assert cfg.hold.heading_deg == 270.0


def test_the_example_config_in_systemd_loads() -> None:
    cfg = load_config(Path(__file__).resolve().parents[2] / "systemd" / "companion.toml")
    assert cfg.link.url.startswith("/dev/")


def test_document_lists_every_key() -> None:
    from companion.config import HoldConfig

    text = document(HoldConfig, "hold")
    assert "| `heading_deg` | `0.0` | a number in [-360, 360] (deg) |" in text
