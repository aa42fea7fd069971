"""Every code example in README.md runs: the Python blocks are executed, the command lines parsed."""

import re
import shlex
from pathlib import Path

import pytest

from flightid.cli import build_parser

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()
BLOCKS = re.findall(r"```(\w*)\n(.*?)```", README, flags=re.DOTALL)
PYTHON = [code for language, code in BLOCKS if language == "python"]
COMMANDS = [line.split("#")[0].strip() for language, code in BLOCKS if language in ("sh", "shell", "console")
            for line in code.splitlines() if line.strip().startswith("flightid ")]


def test_the_readme_has_examples():
    assert PYTHON and COMMANDS


@pytest.mark.parametrize("code", PYTHON, ids=[f"python-{i}" for i in range(len(PYTHON))])
def test_python_example_runs(code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {"__name__": "readme"})


@pytest.mark.parametrize("line", COMMANDS)
def test_command_line_is_one_the_parser_takes(line):
    args, unknown = build_parser().parse_known_args(shlex.split(line)[1:])
    assert not unknown and getattr(args, "func", None), line
