"""Declare a component's parameters once (default, unit, range, choices) and load them from TOML tables.

A component's configuration is a frozen dataclass whose fields are made with :func:`param`. :func:`load_section`
builds it from a TOML table, refusing unknown keys, wrong types and out-of-range values with one line that names the
file, the key, the value and what is allowed. Both the daemon's and the simulator's files use it.

A field may hold its value in SI units while users write it in another unit under another key: ``param(
math.radians(30.0), key="max_bank_deg", unit="deg", scale=DEG_TO_RAD, lo=5.0, hi=60.0)`` declares a field (say
``max_bank_rad``) read from ``max_bank_deg`` in degrees (range and documentation in degrees) and multiplied by
``scale`` once, at load. So each component has one parameter dataclass, in SI units, declared once.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import types
import typing
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, TypeVar

from companion.errors import ConfigError

if TYPE_CHECKING:  # annotations only: the pure core imports no file machinery
    from pathlib import Path

T = TypeVar("T")
DEG_TO_RAD = math.pi / 180.0  # the same factor as math.radians, so values are bit-identical to it


def param(
    default: Any,
    *,
    unit: str = "",
    lo: float | None = None,
    hi: float | None = None,
    choices: tuple[str, ...] | None = None,
    doc: str = "",
    key: str | None = None,
    scale: float | None = None,
) -> Any:
    """A dataclass field carrying its unit, allowed range or choices, and a one-line description.

    ``key`` (with ``scale``): the name users write, in ``unit``; the field holds ``value * scale`` (SI).
    """
    if (key is None) != (scale is None):
        raise ValueError("param(): key and scale go together")
    meta = {"unit": unit, "lo": lo, "hi": hi, "choices": choices, "doc": doc, "key": key, "scale": scale}
    if isinstance(default, (list, dict)):
        frozen = tuple(default) if isinstance(default, list) else types.MappingProxyType(dict(default))
        return dataclasses.field(default_factory=lambda: frozen, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def describe(field: dataclasses.Field[Any], tp: Any) -> str:
    """What a field allows, in words: 'a number in [0, 1] (s)'."""
    m = field.metadata
    if m.get("choices"):
        return "one of " + ", ".join(repr(c) for c in m["choices"])
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return "one of " + ", ".join(repr(c.value) for c in tp)
    kind = _type_name(tp)
    lo, hi = m.get("lo"), m.get("hi")
    if lo is not None and hi is not None:
        kind += f" in [{lo:g}, {hi:g}]"
    elif lo is not None:
        kind += f" >= {lo:g}"
    elif hi is not None:
        kind += f" <= {hi:g}"
    if m.get("unit"):
        kind += f" ({m['unit']})"
    return kind


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin in (types.UnionType, typing.Union):
        return " or ".join(_type_name(a) for a in typing.get_args(tp) if a is not type(None)) + " (or omitted)"
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis and args[0] in (int, float, str):
            return f"a list of {_type_name(args[0]).removeprefix('an ').removeprefix('a ')}s"
        return "a list"
    return {bool: "true or false", int: "an integer", float: "a number", str: "a string"}.get(tp, str(tp))


def _check_value(value: Any, field: dataclasses.Field[Any], tp: Any, where: str) -> Any:
    m = field.metadata
    declared = tp
    origin = typing.get_origin(tp)
    if origin in (types.UnionType, typing.Union):
        if value is None:
            return None
        tp = next(a for a in typing.get_args(tp) if a is not type(None))
        origin = typing.get_origin(tp)

    def bad(why: str) -> ConfigError:
        return ConfigError(f"{where} = {_short_repr(value)}: {why}; allowed: {describe(field, declared)}")

    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        try:
            return tp(value)
        except ValueError:
            raise bad("not a known choice") from None
    if origin is tuple:
        if not isinstance(value, list):
            raise bad("not a list")
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis and args[0] in (int, float, str):
            return tuple(_check_value(v, field, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        return tuple(tuple(v) if isinstance(v, list) else v for v in value)
    if tp is bool:
        if not isinstance(value, bool):
            raise bad("not a boolean")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad("not a number")
        try:
            value = float(value)
        except OverflowError:
            raise bad("too large") from None
        if not math.isfinite(value):
            raise bad("not finite")
    elif tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("not an integer")
    elif tp is str:
        if not isinstance(value, str):
            raise bad("not a string")
        if m.get("choices") and value not in m["choices"]:
            raise bad("not a known choice")
        return value
    if m.get("lo") is not None and value < m["lo"]:
        raise bad("below the minimum")
    if m.get("hi") is not None and value > m["hi"]:
        raise bad("above the maximum")
    return value


def _short_repr(value: Any, limit: int = 60) -> str:
    """repr for one error line: huge integers and long strings are cut (and int repr has a digit limit)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**limit:
        return f"<an integer of about {value.bit_length() * 0.30103:.0f} digits>"
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def load_section(cls: type[T], table: Mapping[str, Any], file: Path | str, section: str) -> T:
    """Build the dataclass ``cls`` from a TOML table, validating every key."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"{file}: [{section}] must be a table, not {table!r}")
    fields = {key_of(f): f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    hints = typing.get_type_hints(cls)
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise ConfigError(
            f"{file}: unknown key {section}.{unknown[0]}; known keys in [{section}]: {', '.join(sorted(fields))}"
        )
    values = {}
    for key, value in table.items():
        field = fields[key]
        name, tp = field.name, hints[field.name]
        if dataclasses.is_dataclass(tp):
            values[name] = load_section(tp, value, file, f"{section}.{key}")  # type: ignore[arg-type]
        else:
            values[name] = _check_value(value, field, tp, f"{file}: {section}.{key}")
            scale = field.metadata.get("scale")
            if scale is not None:
                values[name] = values[name] * scale
    return cls(**values)


def overlay(base: T, parsed: T, table: Mapping[str, Any]) -> T:
    """``base`` with the fields whose keys ``table`` (a TOML table) names taken from ``parsed`` (that table loaded by
    :func:`load_section`), nested tables alike; every other field as in ``base``."""
    fields = {key_of(f): f for f in dataclasses.fields(base)}  # type: ignore[arg-type]
    changes = {}
    for key, value in table.items():
        name = fields[key].name
        new, old = getattr(parsed, name), getattr(base, name)
        changes[name] = (overlay(old, new, value) if isinstance(value, Mapping) and dataclasses.is_dataclass(old)
                         else new)
    return dataclasses.replace(base, **changes)  # type: ignore[type-var]


def to_table(obj: Any) -> dict[str, Any]:
    """A section made by :func:`load_section` as the TOML table that loads it again: the keys users write, values in
    their declared units, enums as their values; a None value is left out (TOML has no null)."""
    table: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if value is None:
            continue
        if dataclasses.is_dataclass(value):
            table[key_of(f)] = to_table(value)
            continue
        scale = f.metadata.get("scale")
        table[key_of(f)] = _plain(value if scale is None else value / scale)
    return table


def _plain(value: Any) -> Any:
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    return value


def key_of(field: dataclasses.Field[Any]) -> str:
    """The name users write for a field: its ``key`` if declared, else the field's own name."""
    key = field.metadata.get("key")
    return key if isinstance(key, str) else field.name


def document(cls: type[Any], section: str) -> str:
    """A markdown table of a section's keys, for docs/."""
    rows = [f"### [{section}]", "", "| key | default | allowed | meaning |", "| --- | --- | --- | --- |"]
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[operator]
        if isinstance(default, types.MappingProxyType):
            default = dict(default)
        elif isinstance(default, enum.Enum):
            default = default.value
        if f.metadata.get("scale") is not None:
            default = round(default / f.metadata["scale"], 9)
        rows.append(f"| `{key_of(f)}` | `{default!r}` | {describe(f, hints[f.name])} | {f.metadata.get('doc', '')} |")
    return "\n".join(rows) + "\n"
