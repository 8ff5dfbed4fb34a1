"""JSON Schemas generated from frozen dataclasses, and fast conversion of their values to and from JSON.

A schema is named after its type (``companion.GpsFix``, ``foxglove.LocationFix``): the dataclass's ``SCHEMA_NAME``
attribute when it has one, else ``companion.`` + the class name. Types map as: ``int`` -> integer, ``float`` ->
number, ``bool`` -> boolean, ``str`` -> string, an Enum -> string (its values), ``X | None`` -> X or null (and the
key may be absent), ``tuple[float, ...]`` of fixed length -> array of that length, ``Mapping[str, float]`` -> object
of numbers, a nested dataclass -> object. Floats are written with ``repr`` precision, so JSON round-trips them bit
for bit; a non-finite float (JSON has none) is written as null. The classes given to :func:`float32_digits` (the
recorder's views: decoded samples, Foxglove messages) have their floats written with 9 significant digits instead,
float32's precision: a float32 value (what MAVLink carries) is given back exactly when read as float32, and about
half of a double's 17 digits are noise bits no view needs. Fields named in ``full`` keep ``repr`` (latitudes and
longitudes: 1e-7 degree at 180 needs 10 digits); a ``Mapping[str, float]`` field's values get 9 digits too.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import re
import types
import typing
from collections.abc import Callable, Iterable, Mapping
from typing import Any

Jsonable = Any
_TO_JSON: dict[type, Callable[[Any], dict[str, Any]]] = {}
_SCHEMAS: dict[type, dict[str, Any]] = {}


def schema_name(cls: type) -> str:
    return str(getattr(cls, "SCHEMA_NAME", f"companion.{cls.__name__}"))


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _optional_inner(tp: Any) -> Any | None:
    """X for ``X | None``; None otherwise."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(tp)) == 2:
            return args[0]
    return None


def type_schema(tp: Any) -> dict[str, Any]:
    """The JSON Schema of one annotated type."""
    inner = _optional_inner(tp)
    if inner is not None:
        return {"anyOf": [type_schema(inner), {"type": "null"}]}
    if tp is bool:
        return {"type": "boolean"}
    if tp is int:
        return {"type": "integer"}
    if tp is float:
        return {"type": "number"}
    if tp is str:
        return {"type": "string"}
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return {"type": "string", "enum": [m.value for m in tp]}
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return dataclass_schema(tp, top=False)
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return {"type": "array", "items": type_schema(args[0])}
        return {"type": "array", "prefixItems": [type_schema(a) for a in args], "items": False,
                "minItems": len(args), "maxItems": len(args)}
    if origin in (Mapping, dict, typing.Mapping) or (isinstance(origin, type) and issubclass(origin, Mapping)):
        return {"type": "object", "additionalProperties": type_schema(args[1])}
    raise TypeError(f"no JSON Schema for {tp!r}")


def dataclass_schema(cls: type, top: bool = True) -> dict[str, Any]:
    """The JSON Schema of a dataclass: every field a property; fields without a None option are required."""
    if top and cls in _SCHEMAS:
        return _SCHEMAS[cls]
    hints = _hints(cls)
    props: dict[str, Any] = {}
    required: list[str] = []
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        props[f.name] = type_schema(tp)
        if _optional_inner(tp) is None:
            required.append(f.name)
    out: dict[str, Any] = {"title": schema_name(cls), "type": "object", "properties": props, "required": required}
    doc = (cls.__doc__ or "").strip()
    if doc and not doc.startswith(cls.__name__ + "("):
        out["description"] = " ".join(doc.split())
    if top:
        out = {"$schema": "https://json-schema.org/draft/2020-12/schema", **out}
        _SCHEMAS[cls] = out
    return out


def schema_bytes(cls: type) -> bytes:
    return json.dumps(dataclass_schema(cls), separators=(",", ":")).encode()


def _converter(tp: Any) -> Callable[[Any], Any] | None:
    """A function from a field's value to JSON, or None when the value is JSON already."""
    inner = _optional_inner(tp)
    if inner is not None:
        conv = _converter(inner)
        if conv is None:
            return None
        return lambda v: None if v is None else conv(v)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return lambda v: v.value
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return to_jsonable
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is tuple:
        item = [_converter(a) for a in args if a is not Ellipsis]
        if all(c is None for c in item):
            return None  # the JSON encoder writes tuples as arrays
        return lambda v: [to_jsonable(x) if dataclasses.is_dataclass(x) else x for x in v]
    if origin is not None and isinstance(origin, type) and issubclass(origin, Mapping):
        return dict
    return None


def _compile(cls: type) -> Callable[[Any], dict[str, Any]]:
    hints = _hints(cls)
    plan = [(f.name, _converter(hints[f.name])) for f in dataclasses.fields(cls)]
    plain = tuple(name for name, conv in plan if conv is None)
    mapped = tuple((name, conv) for name, conv in plan if conv is not None)

    def convert(obj: Any) -> dict[str, Any]:
        out = {name: getattr(obj, name) for name in plain}
        for name, conv in mapped:
            out[name] = conv(getattr(obj, name))
        return out

    return convert


def to_jsonable(obj: Any) -> dict[str, Any]:
    """A dataclass value as a JSON-ready dict (field order is not kept: readers go by name)."""
    cls = type(obj)
    conv = _TO_JSON.get(cls)
    if conv is None:
        conv = _TO_JSON[cls] = _compile(cls)
    return conv(obj)


def _finite_only(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite_only(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):  # tuples too: to_jsonable leaves tuples of floats as they are
        return [_finite_only(v) for v in value]
    return value


_ENCODE = json.JSONEncoder(separators=(",", ":"), allow_nan=False, check_circular=False).encode


def dumps(value: Jsonable) -> bytes:
    """Compact JSON; non-finite floats become null (strict JSON readers refuse NaN)."""
    try:
        return _ENCODE(value).encode()
    except ValueError:
        return _ENCODE(_finite_only(value)).encode()


def from_jsonable(tp: Any, value: Any) -> Any:
    """The inverse of :func:`to_jsonable` for an annotated type (used to rebuild a recorded configuration)."""
    inner = _optional_inner(tp)
    if inner is not None:
        return None if value is None else from_jsonable(inner, value)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return tp(value)
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        hints = _hints(tp)
        names = {f.name for f in dataclasses.fields(tp)}
        return tp(**{k: from_jsonable(hints[k], v) for k, v in value.items() if k in names})
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(from_jsonable(args[0], v) for v in value)
        return tuple(from_jsonable(a, v) for a, v in zip(args, value, strict=True))
    if origin is not None and isinstance(origin, type) and issubclass(origin, Mapping):
        return types.MappingProxyType({k: from_jsonable(args[1], v) for k, v in value.items()})
    if tp is float and isinstance(value, int):
        return float(value)
    return value


# -- fast JSON: one generated function per dataclass ---------------------------------------------------------------
_FAST: dict[type, Callable[[Any], str]] = {}
_NON_FINITE = re.compile(r"[:,\[]-?(?:nan|inf)")  # a float written as nan or inf: a number follows : , or [
_float_repr = float.__repr__  # what the json module writes for a float (and its subclasses, numpy's included)
_string = json.encoder.encode_basestring_ascii
_DIGITS9: dict[type, frozenset[str]] = {}  # class -> the float fields that keep repr precision


def float32_digits(classes: Iterable[type], full: Iterable[str] = ()) -> None:
    """Write the float fields of ``classes`` with 9 significant digits (see the module's docstring), except the
    fields named in ``full``. Call before the classes' first serialisation."""
    keep = frozenset(full)
    for cls in classes:
        if cls in _FAST:
            raise RuntimeError(f"{cls.__name__} was serialised before float32_digits")
        _DIGITS9[cls] = keep


def _floats9(values: Mapping[str, float]) -> str:
    """A string-to-float mapping as a JSON object, its floats with 9 significant digits (an int or bool value raises
    ValueError: :func:`fast_dumps` falls back to the full path)."""
    return "{" + ",".join([f"{_string(k)}:{v:.9}" for k, v in values.items()]) + "}"


def _opt(fn: Callable[[Any], str]) -> Callable[[Any], str]:
    return lambda v: "null" if v is None else fn(v)


def _field_code(tp: Any, expr: str, env: dict[str, Any], short: bool = False, field: bool = True) -> str:
    """A Python expression giving the JSON text of ``expr`` (of annotated type ``tp``), or with ``field`` what goes
    between the braces of an f-string's replacement field; ``short``: floats with 9 significant digits (the format
    spec ``.9``: like ``g``, but always with a point or an exponent, so a JSON number that reads back as a float;
    ``nan``/``inf`` for :func:`fast_dumps` to catch; an int raises ValueError, and fast_dumps falls back)."""
    inner = _optional_inner(tp)
    if inner is not None:
        key = f"_o{len(env)}"
        env[key] = _opt(eval(f"lambda v: {_field_code(inner, 'v', env, short, field=False)}", env))
        return f"{key}({expr})"
    if tp is bool:
        return f'("true" if {expr} else "false")'
    if tp is int:
        return f"str(int({expr}))"
    if tp is float:
        if short:
            return f"{expr}:.9" if field else f'format({expr}, ".9")'
        return f"_fr({expr})"
    if tp is str:
        return f"_s({expr})"
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return f"_s({expr}.value)"
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        key = f"_d{len(env)}"
        env[key] = fast_dumper(tp)
        return f"{key}({expr})"
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if short and origin in (dict, Mapping) and args == (str, float):
        return f"_m9({expr})"
    if origin is tuple and not (len(args) == 2 and args[1] is Ellipsis):
        items = ",".join("{" + _field_code(a, f"{expr}[{i}]", env, short) + "}" for i, a in enumerate(args))
        return f'f"[{items}]"'
    return f"_j({expr})"


def fast_dumper(cls: type) -> Callable[[Any], str]:
    """A generated function writing a dataclass value as compact JSON text, the same as ``dumps(to_jsonable(v))``
    for finite values; it may return text with ``nan``/``inf`` in it, which :func:`fast_dumps` catches."""
    fn = _FAST.get(cls)
    if fn is not None:
        return fn
    hints = _hints(cls)
    env: dict[str, Any] = {"_fr": _float_repr, "_s": _string, "_m9": _floats9, "_j": lambda v: _ENCODE(
        dict(v) if isinstance(v, Mapping) else v)}
    full = _DIGITS9.get(cls)
    parts = []
    for i, f in enumerate(dataclasses.fields(cls)):
        sep = "," if i else ""
        short = full is not None and f.name not in full
        parts.append(f'{sep}"{f.name}":' + "{" + _field_code(hints[f.name], f"o.{f.name}", env, short) + "}")
    body = "".join(parts).replace("'", "\\'")
    made: Callable[[Any], str] = eval(f"lambda o: f'{{{{{body}}}}}'", env)
    _FAST[cls] = made
    return made


def fast_dumps(value: Any) -> bytes:
    """Compact JSON of a dataclass value; falls back to :func:`dumps` for non-finite floats or odd field values."""
    try:
        text = fast_dumper(type(value))(value)
    except (TypeError, AttributeError, ValueError):
        return dumps(to_jsonable(value))
    if ("nan" in text or "inf" in text) and _NON_FINITE.search(text):  # (keys and strings may hold the letters)
        return dumps(to_jsonable(value))
    return text.encode()
