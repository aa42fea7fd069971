"""Reading one TOML table into a scenario section: each key checked against the section's field
types, a wrong one named in one line (``flight.seed = 'x'; expected an integer``)."""

from __future__ import annotations

import dataclasses
import types
import typing

from flightid.errors import InputError


def section_from_table(kind, table: dict, where: str):
    hints = typing.get_type_hints(kind)
    values = {}
    for key, value in table.items():
        if key not in hints:
            names = ", ".join(f.name for f in dataclasses.fields(kind))
            raise InputError(f"{where}.{key}: unknown key; expected one of: {names}")
        values[key] = _coerce(value, hints[key], f"{where}.{key}")
    return kind(**values)


def _coerce(value, hint, where: str):
    origin = typing.get_origin(hint)
    if origin is types.UnionType:                      # float | None: the value is a float
        hint = next(arg for arg in typing.get_args(hint) if arg is not type(None))
        origin = typing.get_origin(hint)
    if hint is bool:
        if not isinstance(value, bool):
            raise InputError(f"{where} = {value!r}; expected true or false")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{where} = {value!r}; expected a number")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"{where} = {value!r}; expected an integer")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise InputError(f"{where} = {value!r}; expected a string")
        return value
    if hint is dict:
        if not isinstance(value, dict):
            raise InputError(f"{where} = {value!r}; expected a table")
        return dict(value)
    if origin is tuple:
        item = typing.get_args(hint)[0]
        if not isinstance(value, list):
            raise InputError(f"{where} = {value!r}; expected a list of {'names' if item is str else 'numbers'}")
        return tuple(_coerce(v, item, where) for v in value)
    raise TypeError(hint)  # pragma: no cover - a field type this reader does not know
