"""The examples of docs/control.md's "Your own controller" run as written."""

from __future__ import annotations

import importlib.util
import re
import tempfile
from pathlib import Path

import numpy as np

PAGE = Path(__file__).resolve().parents[2] / "docs" / "control.md"


def _blocks() -> list[str]:
    text = PAGE.read_text(encoding="utf-8")
    part = text[text.index("\n# Your own controller") :]  # the page's last part
    return re.findall(r"```python\n(.*?)```", part, re.S)


def _run_as_module(source: str, name: str) -> dict[str, object]:
    """Import ``source`` as a module from a file: numba caches only functions that have one.

    The folder is stable, so the loop compiled for the page's law is cached
    between sessions (``simulation.law_kernel``) until the example changes.
    """
    folder = Path(tempfile.gettempdir()) / "formflight-docs-examples"
    folder.mkdir(exist_ok=True)
    path = folder / f"{name}.py"
    if not path.exists() or path.read_text(encoding="utf-8") != source:
        path.write_text(source, encoding="utf-8")
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return vars(module)


def test_the_page_has_both_examples() -> None:
    assert len(_blocks()) == 2


def test_designed_object_example() -> None:
    ns = _run_as_module(_blocks()[0], "docs_control_design_object")
    assert ns["result"].controller == "lqr"  # type: ignore[attr-defined]


def test_own_law_example_flies_its_step() -> None:
    ns = _run_as_module(_blocks()[1], "docs_control_own_law")
    for result in (ns["result"], ns["mine"]):
        assert result.controller == "hover-pd"  # type: ignore[attr-defined]
        # The step-response setpoint is reached: the law flew in the loop.
        final = result.positions[-1]  # type: ignore[attr-defined]
        target = result.position_setpoints[-1]  # type: ignore[attr-defined]
        np.testing.assert_allclose(final, target, atol=0.02)
