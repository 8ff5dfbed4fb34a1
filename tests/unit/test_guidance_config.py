"""[guidance], [npfg] and [tecs]: defaults, units converted once at load, clear one-line errors."""

from __future__ import annotations

import math

import pytest

from companion.config import parse_config
from companion.errors import ConfigError
from companion.factory import build_core
from companion.guidance.follow import MissionGuidance
from companion.guidance.hold import HeadingAltitudeHold


def test_the_default_law_is_the_hold_and_nothing_changes() -> None:
    cfg = parse_config({})
    assert cfg.guidance.law == "hold"
    assert isinstance(build_core(cfg).guidance, HeadingAltitudeHold)


def test_the_mission_law_is_built_with_its_sections() -> None:
    cfg = parse_config({"guidance": {"law": "mission", "airspeed_mps": 22.0},
                        "npfg": {"period_s": 12.0, "max_bank_deg": 40.0},
                        "tecs": {"pitch_max_deg": 20.0, "throttle_trim": 0.4}})
    guidance = build_core(cfg).guidance
    assert isinstance(guidance, MissionGuidance)
    assert guidance.config.airspeed_mps == 22.0
    assert guidance.npfg.period_s == 12.0
    assert guidance.npfg.config.max_bank_rad == pytest.approx(math.radians(40.0))
    assert guidance.tecs.config.pitch_max_rad == pytest.approx(math.radians(20.0))
    assert guidance.not_ready() == "no mission"


@pytest.mark.parametrize(("data", "message"), [
    ({"guidance": {"law": "l1"}}, "c.toml: guidance.law = 'l1': not a known choice; allowed: one of 'hold', 'mission'"),
    ({"npfg": {"max_bank_deg": 70}}, "c.toml: npfg.max_bank_deg = 70.0: above the maximum"),
    ({"tecs": {"pitch_min_deg": 5}}, "c.toml: tecs.pitch_min_deg = 5.0: above the maximum"),
    ({"tecs": {"throttle_trim": 0.9, "throttle_max": 0.8}},
     "c.toml: tecs.throttle_trim = 0.9 must lie in [tecs.throttle_min, tecs.throttle_max] = [0, 0.8]"),
    ({"tecs": {"time_const": 5}}, "c.toml: unknown key tecs.time_const; known keys in [tecs]:"),
])
def test_bad_values_are_named(data: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_config(data, "c.toml")
    assert message in str(err.value)
    assert "\n" not in str(err.value)
