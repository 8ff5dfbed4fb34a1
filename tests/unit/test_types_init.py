"""The fast ``__init__`` of the frozen samples and outputs (companion.types.fast_frozen_init) builds exactly what the
dataclass-generated one builds: same fields from positional and keyword arguments, same defaults, a fresh call of
each default factory, the same errors, still frozen."""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any

import pytest

from companion import types
from companion.types import EMPTY_DIAGNOSTICS, ImuSample, StepResult, fast_frozen_init


def _generated(cls: type) -> type:
    """The same class with its dataclass-generated __init__ (made again from the fields)."""
    fields = [(f.name, f.type, f) for f in dataclasses.fields(cls)]
    return dataclasses.make_dataclass(cls.__name__, fields, frozen=True, slots=True)


def _args(cls: type) -> list[Any]:
    return [f"v{i}" for i, f in enumerate(dataclasses.fields(cls))
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]


def _as_tuple(obj: Any) -> tuple[Any, ...]:
    return tuple(getattr(obj, f.name) for f in dataclasses.fields(obj))


@pytest.mark.parametrize("cls", types.FAST_INIT, ids=lambda c: c.__name__)
def test_same_values_as_the_generated_init(cls: type) -> None:
    ref = _generated(cls)
    assert cls.__init__ is not ref.__init__  # type: ignore[misc]
    assert cls.__init__.__module__ == "companion.types"  # type: ignore[misc]
    required = _args(cls)
    assert _as_tuple(cls(*required)) == _as_tuple(ref(*required))
    names = [f.name for f in dataclasses.fields(cls)]
    everything = [f"w{i}" for i in range(len(names))]
    assert _as_tuple(cls(*everything)) == _as_tuple(ref(*everything)) == tuple(everything)
    kw = dict(zip(names, everything, strict=True))
    assert _as_tuple(cls(**kw)) == tuple(everything)
    assert str(inspect.signature(cls)) == str(inspect.signature(ref))
    with pytest.raises(TypeError):
        cls(*everything, "one too many")
    with pytest.raises(TypeError):
        cls(**kw, not_a_field=1)
    if required:
        with pytest.raises(TypeError):
            cls()
    obj = cls(*required)
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(obj, names[0], "changed")
    assert obj == cls(*required)
    try:
        expected = hash(ref(*required))
    except TypeError:  # a field's default is unhashable (StepResult's diagnostics mapping): so is the object
        with pytest.raises(TypeError):
            hash(obj)
    else:
        assert hash(obj) == expected


def test_defaults_and_factories() -> None:
    s = ImuSample(5, (0.0, 0.0, -9.8), (0.1, 0.2, 0.3))
    assert s.instance == 0 and s == ImuSample(time_us=5, accel_frd_mps2=(0.0, 0.0, -9.8),
                                             gyro_frd_radps=(0.1, 2e-1, 0.3), instance=0)
    r = StepResult(7)
    assert r.diagnostics is EMPTY_DIAGNOSTICS and r.events == () and r.nav is None
    assert dataclasses.replace(r, mission_seq=3) == StepResult(7, mission_seq=3)


def test_a_factory_is_called_for_each_object() -> None:
    @dataclasses.dataclass(frozen=True, slots=True)
    class Bag:
        n: int
        items: list[int] = dataclasses.field(default_factory=list)

    fast_frozen_init(Bag)
    a, b = Bag(1), Bag(2)
    assert a.items == [] and a.items is not b.items
    assert Bag(3, [4]).items == [4]
