"""Loading profiles: YAML → frozen dataclasses, with one-line errors naming file and key.

Every parameter class is a frozen dataclass whose fields are declared with :func:`param`, which
records the unit and the allowed range. :func:`build` turns a mapping read from YAML into such a
class: unknown keys, missing keys, wrong types, non-finite numbers and values outside the range
raise :class:`~hil.errors.ConfigError` naming the file and the dotted key. Every number has a
lower and an upper bound (tests/test_config.py walks the profiles to hold it), so no value can
overflow a computation, allocate without limit or switch a safety check off by being huge.
:func:`check_number` is the same check for one value; the command line's bounded-number type
(hil.cli.number) uses it. :func:`load_yaml` (from enps_drivers.yamlfile) refuses a key given twice.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from pathlib import Path
from typing import Any, Literal, Mapping, TypeVar


from enps_drivers.yamlfile import load_yaml  # noqa: F401 (re-exported: the profiles read YAML through here)
from hil.errors import ConfigError

T = TypeVar("T")


def bounds(*, unit: str = "", gt: float | None = None, ge: float | None = None,
           lt: float | None = None, le: float | None = None) -> dict:
    """The unit and range of one number: what :func:`param` records and :func:`check_number`
    checks."""
    return {"unit": unit, "gt": gt, "ge": ge, "lt": lt, "le": le}


def param(default: Any = dataclasses.MISSING, *, unit: str = "", gt: float | None = None,
          ge: float | None = None, lt: float | None = None, le: float | None = None,
          items: tuple[dict, ...] | None = None, doc: str = "") -> Any:
    """A dataclass field with a unit, a range and a one-line description (saying why the
    range is what it is).

    ``gt``/``ge``/``lt``/``le`` bound a number (or every item of a tuple of numbers);
    ``items`` gives each position of a fixed-length tuple its own :func:`bounds` (the
    (time s, speed rpm) points of a cycle).
    """
    meta = bounds(unit=unit, gt=gt, ge=ge, lt=lt, le=le) | {"items": items, "doc": doc}
    if isinstance(default, (list, dict)):
        raise ValueError("use a tuple or a default_factory-free immutable default")
    return dataclasses.field(default=default, metadata=meta)


def build(cls: type[T], data: Any, path: str | Path, key: str = "") -> T:
    """Build the frozen dataclass ``cls`` from ``data`` (a mapping read from ``path``)."""
    if not isinstance(data, Mapping):
        raise ConfigError(path, key or None, f"expected a mapping, got {_kind(data)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(map(str, data)) - set(fields))
    if unknown:
        raise ConfigError(path, _join(key, unknown[0]),
                          f"unknown key (expected one of: {', '.join(fields)})")
    values = {}
    for name, f in fields.items():
        sub = _join(key, name)
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(path, sub, "missing")
            continue
        values[name] = _convert(hints[name], data[name], path, sub, f.metadata)
    try:
        return cls(**values)
    except (ValueError, TypeError, ArithmeticError) as exc:  # __post_init__ cross-checks
        raise ConfigError(path, key or None, str(exc)) from None


def _convert(tp: Any, value: Any, path, key: str, meta: Mapping) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _convert(inner, value, path, key, meta)
    if origin is Literal:
        if value not in args:
            raise ConfigError(path, key, f"expected one of {', '.join(map(repr, args))}, got {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(path, key, f"expected a list, got {_kind(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, path, f"{key}[{i}]", meta) for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(path, key, f"expected {len(args)} items, got {len(value)}")
        per_item = meta.get("items") or (meta,) * len(args)
        return tuple(_convert(a, v, path, f"{key}[{i}]", m)
                     for i, (a, v, m) in enumerate(zip(args, value, per_item)))
    if dataclasses.is_dataclass(tp):
        return build(tp, value, path, key)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(path, key, f"expected true or false, got {_kind(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(path, key, f"expected an integer, got {_kind(value)}")
        return check_number(value, meta, path, key)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            hint = ""
            if isinstance(value, str) and _looks_numeric(value):
                hint = " (YAML 1.1 reads 9.5e6 as text: write 9.5e+6 or 9.5e+06)"
            raise ConfigError(path, key, f"expected a number{_unit(meta)}, got {_kind(value)}{hint}")
        try:
            value = float(value)
        except OverflowError:  # an integer beyond any float
            raise ConfigError(path, key, f"expected a finite number, got {_g(value)}") from None
        return check_number(value, meta, path, key)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(path, key, f"expected a string, got {_kind(value)}")
        return value
    raise TypeError(f"config type {tp!r} of {key} is not supported")


_BOUNDS = (("gt", lambda v, b: v > b, ">"), ("ge", lambda v, b: v >= b, ">="),
           ("lt", lambda v, b: v < b, "<"), ("le", lambda v, b: v <= b, "<="))


def check_number(value: int | float, meta: Mapping, path, key: str | None) -> int | float:
    """``value`` itself if it is finite and within ``meta``'s :func:`bounds`; ConfigError
    naming ``path`` and ``key`` otherwise."""
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(path, key, f"expected a finite number, got {value}")
    unit = f" {meta['unit']}" if meta.get("unit") else ""
    for bound, ok, word in _BOUNDS:
        b = meta.get(bound)
        if b is not None and not ok(value, b):
            raise ConfigError(path, key, f"expected {word} {b:g}{unit}, got {_g(value)}")
    return value


def _g(value: int | float) -> str:
    """A number for a message; an integer too long for a float is shortened, not converted."""
    if isinstance(value, int) and abs(value) >= 10**16:
        return f"{'-' if value < 0 else ''}~1e{int(value.bit_length() * math.log10(2))}"
    return f"{value:g}"


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _unit(meta: Mapping) -> str:
    return f" in {meta['unit']}" if meta.get("unit") else ""


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, (str, int, float)) and not isinstance(value, bool):
        return f"{type(value).__name__} {value!r}"
    return type(value).__name__


def _join(key: str, name: str) -> str:
    return f"{key}.{name}" if key else name


def describe(cls: type) -> list[tuple[str, str, str, str]]:
    """(name, unit, default, doc) of each field: the source of the parameter tables in docs."""
    rows = []
    for f in dataclasses.fields(cls):
        if not f.init:
            continue  # derived at construction, not a parameter
        default = "" if f.default is dataclasses.MISSING else repr(f.default)
        rows.append((f.name, f.metadata.get("unit", ""), default, f.metadata.get("doc", "")))
    return rows
