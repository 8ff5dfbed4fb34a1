"""The replay's sink skips result_records for a step with nothing to write; that shortcut must agree with
result_records for every StepResult field, so a field added to either side fails here first."""

from __future__ import annotations

import dataclasses
from types import MappingProxyType
from typing import Any

import pytest

from companion.logs.layout import RECORDED_RESULT_FIELDS, result_records, writes_nothing
from companion.types import (
    AttitudeSetpoint,
    EngageEvent,
    EngageState,
    HeightDatum,
    ModeRequest,
    NavOrigin,
    NavState,
    StepResult,
    TrackEstimate,
)

ORIGIN = NavOrigin(47.0, 8.0, 500.0, HeightDatum.AMSL)
SET: dict[str, Any] = {
    "nav": NavState(10, 47.0, 8.0, 500.0, (1.0, 2.0, -3.0), (15.0, 0.0, 0.0), 0.1, 0.05, 1.5, 15.0, 15.5, "fc",
                    True, ORIGIN),
    "setpoint": AttitudeSetpoint(10, 0.1, 0.0, 1.5, 0.5),
    "mode_request": ModeRequest(10, "why"),
    "events": (EngageEvent(10, EngageState.CONTROLLING, "go"),),
    "track": TrackEstimate(10, "lkf", (1.0, 2.0), (3.0, 4.0), 0.5),
    "diagnostics": MappingProxyType({"nav.x": 1.0}),
    "mission_seq": 3,
}


def test_every_step_result_field_is_known() -> None:
    names = {f.name for f in dataclasses.fields(StepResult)}
    assert names == {"time_us", *SET}
    assert set(RECORDED_RESULT_FIELDS) <= names


def test_an_empty_step_writes_nothing() -> None:
    assert writes_nothing(StepResult(10)) and result_records(StepResult(10)) == []


@pytest.mark.parametrize("name", sorted(SET))
def test_the_shortcut_agrees_with_result_records(name: str) -> None:
    step = StepResult(10, **{name: SET[name]})
    writes = bool(result_records(step)) or bool(result_records(step, foxglove_nav=False))
    assert writes == (name in RECORDED_RESULT_FIELDS)
    assert writes_nothing(step) == (not writes)
