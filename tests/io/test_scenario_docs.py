"""The examples of docs/scenarios.md's "Scenarios in Python" run, and print what it says."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

DOC = Path(__file__).parents[2] / "docs" / "scenarios.md"


def _section_blocks() -> list[str]:
    text = DOC.read_text()
    section = text[text.index("## Scenarios in Python\n") :]
    section = section[: section.index("\n## ", 1)]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def test_the_python_examples_run_in_order_and_print_the_lines_shown() -> None:
    blocks = _section_blocks()
    assert len(blocks) == 3
    namespace: dict[str, object] = {}
    for block in blocks:
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            exec(compile(block, str(DOC), "exec"), namespace)
        # A block's trailing "# ..." lines are what it prints.
        shown = [line[2:] for line in block.splitlines() if line.startswith("# ")]
        assert out.getvalue().splitlines() == shown
