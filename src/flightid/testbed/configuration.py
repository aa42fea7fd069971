"""The configuration reference, docs/configuration.md, made from the code so that it cannot drift.

Every table of the scenario file and every key of it: the type and the default come from the
dataclasses (:mod:`flightid.testbed.scenario`, :class:`~flightid.testbed.faults.Faults`), the
choices from the constants the checks use, the unit from the key's name (``_s``, ``_deg``, ``_m``,
``_hz``, ``_m_s``) or from a ``[unit]`` that ends its description, and the description from the
commented examples in the docstrings of :mod:`flightid.testbed.scenario` and
:mod:`flightid.testbed.faults`, whose lines read:

- ``[table]  # what the table is``;
- ``key = default  # what it is``, continued by comment lines below it;
- ``# key = value  # what it is``: a key that has no default (it is left unset).

A key of a dataclass that its example does not describe, or an example's key that no dataclass
has, is an :class:`~flightid.errors.InputError`. Regenerate the reference after changing a key::

    python -m flightid.testbed.configuration > docs/configuration.md
"""

from __future__ import annotations

import dataclasses
import math
import re
import sys
import textwrap
import types
import typing
from dataclasses import dataclass

import tomli_w

from flightid.aircraft.jsbsim_model import AIRFRAMES
from flightid.errors import InputError
from flightid.testbed import faults as faults_module
from flightid.testbed import scenario as scenario_module
from flightid.testbed.faults import STATES
from flightid.testbed.scenario import (
    EXCITATION_ENTRIES,
    EXCITATION_KINDS,
    INPUT_FORMS,
    PLANTS,
    REFERENCE_DESIGNS,
    Scenario,
)

#: The command that writes the reference.
REGENERATE = "python -m flightid.testbed.configuration > docs/configuration.md"

#: The values a key takes, where a fixed list of them is checked.
CHOICES = {
    ("flight", "plant"): PLANTS,
    ("flight", "airframe"): AIRFRAMES,
    ("estimator", "input"): INPUT_FORMS,
    ("excitation", "kind"): EXCITATION_KINDS,
    ("excitation", "enters"): EXCITATION_ENTRIES,
    ("reference_model", "design"): REFERENCE_DESIGNS,
    ("faults", "dropout_state"): ("", *STATES, "all"),
    ("faults", "stuck_state"): ("", *STATES),
}

#: Units a key's name carries, by the suffix of its name (the longest suffix that matches).
NAME_UNITS = {"_m_s": "m/s", "_s": "s", "_deg": "deg", "_m": "m", "_hz": "Hz"}


@dataclass(frozen=True)
class ExampleKey:
    """One key of a commented example: its value as written and what the comment says it is."""

    name: str
    value: str
    description: str
    unset: bool = False


@dataclass(frozen=True)
class ExampleTable:
    """One table of a commented example: what it is and its keys, in order."""

    name: str
    description: str
    keys: dict[str, ExampleKey]


_TABLE_LINE = re.compile(r"^\[(?P<name>\w+)\]\s*(?:#\s*(?P<description>.*))?$")
_KEY_LINE = re.compile(r"^(?P<unset>#\s*)?(?P<name>\w+)\s*=\s*(?P<value>[^#]*?)\s*(?:#\s*(?P<description>.*))?$")
_UNIT = re.compile(r"\s*\[(?P<unit>[^\]]+)\]$")


def example_text(docstring: str) -> str:
    """The commented example of a module docstring: the literal block after its first ``::``."""
    _, found, rest = docstring.partition("::\n")
    if not found:
        raise InputError("configuration: the module docstring has no commented example; expected a block after ::")
    lines = []
    for line in rest.splitlines():
        if line.strip() and not line.startswith(" "):
            break
        lines.append(line)
    return textwrap.dedent("\n".join(lines)).strip() + "\n"


def parse_example(docstring: str) -> dict[str, ExampleTable]:
    """The tables of the commented example in ``docstring`` (the grammar: module docstring)."""
    tables: dict[str, ExampleTable] = {}
    table, key = None, None
    for line in example_text(docstring).splitlines():
        text = line.strip()
        if not text:
            key = None
            continue
        if match := _TABLE_LINE.match(text):
            table = ExampleTable(name=match["name"], description=match["description"] or "", keys={})
            tables[table.name] = table
            key = None
        elif (match := _KEY_LINE.match(text)) and table is not None:
            key = ExampleKey(name=match["name"], value=match["value"], description=match["description"] or "",
                             unset=bool(match["unset"]))
            table.keys[key.name] = key
        elif text.startswith("#") and key is not None:             # the description goes on
            key = dataclasses.replace(key, description=f"{key.description} {text.lstrip('# ')}".strip())
            table.keys[key.name] = key
    return tables


def configuration_reference() -> str:
    """docs/configuration.md: every table and key of the scenario file (module docstring)."""
    tables = {**parse_example(scenario_module.__doc__), **parse_example(faults_module.__doc__)}
    lines = [
        "# Configuration reference",
        "",
        "A scenario file is TOML with one table per part of the run; every key is optional and defaults to the",
        "paper's FC2 experiment. `flightid fly --config FILE` flies one (every run folder's `config.toml` is",
        "one: the run's scenario); a command-line flag overrides the file (`flightid COMMAND --help`;",
        "`--fault KEY=VALUE` sets a key of `[faults]`). A key's unit is the one its name ends with (`_s`,",
        "`_deg`, `_m`, `_hz`, `_m_s`) or the one the table gives; angles are in degrees here (a run folder's",
        "history.csv is in radians).",
        "",
        "Generated from the code (src/flightid/testbed/configuration.py; the descriptions are the comments",
        "of the examples in the docstrings of scenario.py and faults.py); a test fails when the code and this",
        f"file disagree. Regenerate it with `{REGENERATE}`.",
        "",
        "Tables: " + ", ".join(f"[`[{name}]`](#{name})" for name in scenario_tables()) + ".",
    ]
    for name, kind in scenario_tables().items():
        lines += ["", *table_reference(name, kind, tables.get(name))]
    lines += ["", "## The default scenario", "", "As a run folder's `config.toml` writes it:", "", "```toml",
              Scenario().to_toml().strip(), "```"]
    return "\n".join(lines) + "\n"


def scenario_tables() -> dict[str, type]:
    """The tables of a scenario file, in order, and the dataclass of each."""
    default = Scenario()
    return {table.name: type(getattr(default, table.name)) for table in dataclasses.fields(Scenario)}


def table_reference(name: str, kind: type, example: ExampleTable | None) -> list[str]:
    """The markdown section of one table: what it is, then a row per key of ``kind``."""
    where = f"{kind.__module__} docstring's example: [{name}]"
    if example is None:
        raise InputError(f"{where} is missing; expected a line `[{name}]  # what it is` (then: {REGENERATE})")
    fields = {f.name: f for f in dataclasses.fields(kind)}
    for key in example.keys:
        if key not in fields:
            raise InputError(f"{where} {key}: no such key in {kind.__name__}; expected one of: {', '.join(fields)}")
    hints = typing.get_type_hints(kind)
    default = kind()
    about = example.description or (kind.__doc__ or "").strip().split("\n\n")[0]
    lines = [f"## [{name}]", "", _sentence(" ".join(about.split())), "",
             "| key | type | default | unit | what it is |", "|---|---|---|---|---|"]
    for key, described in ((key, example.keys.get(key)) for key in fields):
        if described is None or not described.description:
            raise InputError(f"{where} {key} has no description; expected a line `{key} = "
                             f"{_toml_value(getattr(default, key))}  # what it is` (then: {REGENERATE})")
        description, unit = _description_and_unit(key, described.description)
        value = getattr(default, key)
        choices = CHOICES.get((name, key))
        kind_text = _type_text(hints[key]) + (": " + ", ".join(f"`{c}`" if c else '`""`' for c in choices)
                                              if choices else "")
        lines.append(f"| `{key}` | {kind_text} | {'not set' if value is None else f'`{_toml_value(value)}`'} "
                     f"| {unit} | {description.strip().replace('|', '/')} |")
    return lines


def _type_text(hint) -> str:
    if typing.get_origin(hint) is types.UnionType:                 # float | None: an optional number
        hint = next(arg for arg in typing.get_args(hint) if arg is not type(None))
    if typing.get_origin(hint) is tuple:
        return f"list of {_type_text(typing.get_args(hint)[0])}s"
    return {str: "string", float: "number", int: "integer", bool: "boolean", dict: "table"}[hint]


def _toml_value(value) -> str:
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return tomli_w.dumps({"value": value}).partition("= ")[2].strip()


def _description_and_unit(key: str, description: str) -> tuple[str, str]:
    """The description without a final ``[unit]``, and the unit: that one, else the name's."""
    if match := _UNIT.search(description):
        return description[:match.start()], match["unit"]
    suffix = max((s for s in NAME_UNITS if key.endswith(s)), key=len, default=None)
    return description, NAME_UNITS[suffix] if suffix else ""


def _sentence(text: str) -> str:
    text = text.strip()
    return text[:1].upper() + text[1:] + ("" if text.endswith(".") else ".") if text else text


if __name__ == "__main__":
    sys.stdout.write(configuration_reference())
