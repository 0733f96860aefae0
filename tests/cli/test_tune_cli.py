"""`formflight tune` as a user runs it: a short study, run again to go on; bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from formflight.io.scenario import load_scenario
from tests.cli.test_cli import _bad, ff


def test_a_short_study_writes_its_journal_and_best_gains(tmp_path: Path) -> None:
    # Going on from a stored study is tests/studies/test_tune.py's; this is the command.
    res = ff("tune", "step-response", "--controller", "lqr", "--sampler", "random",
             "--workers", "1", "--trials", "3", "--out", str(tmp_path), "--json")  # fmt: skip
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["trials"] == 3 and Path(summary["storage"]).is_file()
    best = summary["best"]
    tuned = load_scenario(best["scenario"])
    assert tuned.controller.type == "lqr" and best["settling_time_s"] > 0


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--sampler", "magic"], ["--sampler", "magic"]),
        (["--scheduler", "tcp://127.0.0.1:9"], ["--scheduler"]),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, args: list[str], words: list[str]
) -> None:
    _bad(ff("tune", "step-response", "--out", str(tmp_path), *args), *words)
