"""docs/configuration.md is the code's: every key described, every default as the dataclasses have it."""

import dataclasses
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from flightid.control.reference import HandlingQualities
from flightid.errors import InputError
from flightid.testbed import faults, scenario
from flightid.testbed.configuration import (
    REGENERATE,
    ExampleKey,
    ExampleTable,
    configuration_reference,
    example_text,
    parse_example,
    scenario_tables,
    table_reference,
)
from flightid.testbed.scenario import Scenario

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = ROOT / "docs" / "configuration.md"


def test_the_reference_is_the_codes():
    assert REFERENCE.read_text() == configuration_reference(), f"docs/configuration.md is out of date: {REGENERATE}"


def test_the_command_writes_the_reference():
    run = subprocess.run([sys.executable, "-m", "flightid.testbed.configuration"], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    assert run.stdout == configuration_reference()


def defaults_as_toml(table) -> dict:
    values = dataclasses.asdict(table)
    return {key: list(value) if isinstance(value, tuple) else value for key, value in values.items()
            if value is not None}


def test_the_commented_examples_are_the_defaults():
    # Both examples are TOML: read as a scenario file, each says every default the dataclasses have.
    written = {**tomllib.loads(example_text(scenario.__doc__)), **tomllib.loads(example_text(faults.__doc__))}
    default = Scenario()
    assert sorted(written) == sorted(scenario_tables())
    for name in scenario_tables():
        assert written[name] == defaults_as_toml(getattr(default, name)), name
    # The reference model's targets are unset; the example shows the values they then take.
    shown = parse_example(scenario.__doc__)["reference_model"].keys
    targets = {key: float(item.value) for key, item in shown.items() if item.unset}
    assert targets == {key: getattr(HandlingQualities(), key) for key in targets} and len(targets) == 3


def test_every_table_and_key_is_in_the_reference():
    text = configuration_reference()
    for name, kind in scenario_tables().items():
        assert f"## [{name}]" in text
        for field in dataclasses.fields(kind):
            assert f"| `{field.name}` |" in text, (name, field.name)


@dataclasses.dataclass(frozen=True)
class Wings:
    span_m: float = 9.45
    sweep_deg: float = 40.0


def test_a_key_without_its_description_is_refused_with_the_command_to_regenerate():
    described = ExampleTable(name="wings", description="the wings", keys={
        "span_m": ExampleKey(name="span_m", value="9.45", description="wing span")})
    with pytest.raises(InputError, match=r"\[wings\] sweep_deg has no description; expected a line `sweep_deg = "
                                         r"40.0  # what it is` .*python -m flightid.testbed.configuration"):
        table_reference("wings", Wings, described)
    stale = dataclasses.replace(described, keys={**described.keys, "sweep_deg": ExampleKey(
        name="sweep_deg", value="40.0", description="sweep"), "dihedral_deg": ExampleKey(
        name="dihedral_deg", value="-3.0", description="dihedral")})
    with pytest.raises(InputError, match="dihedral_deg: no such key in Wings"):
        table_reference("wings", Wings, stale)
    rows = table_reference("wings", Wings, dataclasses.replace(stale, keys={
        k: v for k, v in stale.keys.items() if k != "dihedral_deg"}))
    assert rows[-2:] == ["| `span_m` | number | `9.45` | m | wing span |",
                         "| `sweep_deg` | number | `40.0` | deg | sweep |"]


def test_the_example_grammar():
    parsed = parse_example('''Example::

    [engine]                  # the engine
    thrust_n = 1.0            # rated thrust, continued
                              # on the next line [N]
    # spool_s = 2.0           # unset: the default spool time
''')
    keys = parsed["engine"].keys
    assert parsed["engine"].description == "the engine"
    assert keys["thrust_n"] == ExampleKey(name="thrust_n", value="1.0", description="rated thrust, continued on "
                                          "the next line [N]")
    assert keys["spool_s"].unset and keys["spool_s"].value == "2.0"
