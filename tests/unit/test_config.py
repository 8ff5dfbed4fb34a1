"""Bad configuration is refused with one line naming the file, the key, the value and what is allowed."""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import pytest

from companion.config import parse_config
from companion.config_file import load_config
from companion.errors import ConfigError
from companion.params import document
from companion.types import LogLevel, Profile, TrackerKind


def test_defaults_are_valid() -> None:
    cfg = parse_config({})
    assert cfg.control.profile is Profile.ARDUPLANE
    assert cfg.tracker.kind is TrackerKind.NONE
    assert cfg.log.level is LogLevel.INFO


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
    assert cfg.hold.heading_rad == math.radians(270.0)


def test_degree_keys_are_held_in_radians_converted_once_at_load() -> None:
    hold = parse_config({"hold": {"heading_deg": 90, "max_bank_deg": 20.0, "pitch_per_climb_deg": 4.0}}).hold
    assert (hold.heading_rad, hold.max_bank_rad) == (math.radians(90.0), math.radians(20.0))  # bit for bit
    assert hold.pitch_per_climb_rad_per_mps == math.radians(4.0)
    with pytest.raises(ConfigError, match=re.escape("hold.max_bank_deg = 70.0: above the maximum; allowed: a number "
                                                    "in [5, 60] (deg)")):
        parse_config({"hold": {"max_bank_deg": 70}})
    with pytest.raises(ConfigError, match=re.escape("unknown key hold.max_bank_rad")):
        parse_config({"hold": {"max_bank_rad": 0.3}})


def test_enum_options_load_as_members() -> None:
    cfg = parse_config({"control": {"profile": "px4"}, "tracker": {"kind": "ukf"}, "log": {"level": "debug"}})
    assert (cfg.control.profile, cfg.tracker.kind, cfg.log.level) == (Profile.PX4, TrackerKind.UKF, LogLevel.DEBUG)


def test_the_old_single_freshness_key_is_refused_with_its_new_name() -> None:
    renamed = "c.toml: control.max_input_age_s was renamed control.max_attitude_age_s"
    with pytest.raises(ConfigError, match=re.escape(renamed)):
        parse_config({"control": {"max_input_age_s": 0.5}}, "c.toml")


def test_the_example_config_in_systemd_loads() -> None:
    cfg = load_config(Path(__file__).resolve().parents[2] / "systemd" / "companion.toml")
    assert cfg.link.url.startswith("/dev/")


def test_document_lists_every_key() -> None:
    from companion.config import HoldConfig

    text = document(HoldConfig, "hold")
    assert "| `heading_deg` | `0.0` | a number in [-360, 360] (deg) |" in text
    assert "| `max_bank_deg` | `30.0` | a number in [5, 60] (deg) |" in text


def test_an_overlay_sets_only_the_keys_it_names_and_checks_them_with_the_rest() -> None:
    from companion.config import overlay_config

    base = parse_config({"hold": {"heading_deg": 45.0, "airspeed_mps": 12.0}, "tecs": {"throttle_max": 0.9}})
    tuned = overlay_config(base, {"hold": {"airspeed_mps": 14.0}, "nav": {"gps_delay_s": 0.1}})
    assert tuned.hold.heading_rad == pytest.approx(math.radians(45.0))  # as in the base (a key with a unit)
    assert tuned.hold.airspeed_mps == 14.0 and tuned.nav.gps_delay_s == 0.1
    assert tuned.tecs == base.tecs and tuned.link == base.link
    # a key valid alone but not with the base's others: refused as parse_config would
    with pytest.raises(ConfigError, match="throttle_trim"):
        overlay_config(base, {"tecs": {"throttle_trim": 0.95}})
    with pytest.raises(ConfigError, match=re.escape("unknown key hold.heading")):
        overlay_config(base, {"hold": {"heading": 1.0}})


def test_config_toml_loads_the_same_configuration_again() -> None:
    from companion.config_file import config_toml

    tuned = parse_config({"hold": {"heading_deg": 33.3, "max_bank_deg": 27.0}, "tracker": {"kind": "ukf"},
                          "link": {"gcs_system_ids": [255, 250]}, "nav": {"estimator": "ins_ekf"}})
    text = config_toml(tuned)
    assert "heading_deg = 33.3" in text  # the key and the unit users write, not heading_rad
    again = parse_config(tomllib.loads(text))
    assert again == tuned and config_toml(again) == text
