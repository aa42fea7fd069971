"""docs/python.md runs: its Python blocks, in order and in one namespace (a notebook's session)."""

import re
from pathlib import Path

PAGE = Path(__file__).resolve().parents[1] / "docs" / "python.md"
BLOCKS = re.findall(r"```python\n(.*?)```", PAGE.read_text(), flags=re.DOTALL)


def test_the_page_has_its_worked_example():
    assert len(BLOCKS) >= 5


def test_the_blocks_run_in_order(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "python_docs"}
    for number, code in enumerate(BLOCKS, start=1):
        exec(compile(code, f"docs/python.md, block {number}", "exec"), namespace)
