"""`formflight reconfigure-detected`: JSON rows, the summary table, and refused options."""

from __future__ import annotations

import dataclasses
import json

import pytest
from typer.testing import CliRunner

from formflight.cli.main import app
from formflight.studies import detected_reform as dr
from formflight.studies import reconfigure_bench as rb
from tests.cli.test_cli import _bad, ff
from tests.simulation.test_reconfigure_bench import SMALL

FIELDS = [f.name for f in dataclasses.fields(dr.DetectedRow)]


@pytest.fixture
def small(monkeypatch: pytest.MonkeyPatch) -> None:
    # The quick benchmark, one swarm smaller still: the command's code path, a test's budget.
    monkeypatch.setattr(rb, "QUICK_SWARMS", SMALL)


def test_json_has_a_row_per_flight_with_every_field(small: None) -> None:
    args = ["reconfigure-detected", "--quick", "--methods", "distance", "--links", "perfect"]
    res = CliRunner().invoke(app, [*args, "--json"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)["results"]
    # Two failure sets times two faults.
    assert [(r["variation"], r["fault"]) for r in rows] == [
        ("clustered", "engine"), ("clustered", "radio"),
        ("scattered", "engine"), ("scattered", "radio"),
    ]  # fmt: skip
    for row in rows:
        assert list(row) == FIELDS
        assert row["agree"] and row["false_declarations"] == 0


def test_table_summarises_each_fault_and_link_preset(small: None) -> None:
    res = CliRunner().invoke(
        app, ["reconfigure-detected", "--quick", "--methods", "time", "--faults", "radio",
              "--links", "perfect,lossy"],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    lines = [ln.split() for ln in res.stdout.splitlines()]
    assert [ln[:2] for ln in lines if ln[:1] == ["radio"]] == [
        ["radio", "perfect"], ["radio", "lossy"],
    ]  # fmt: skip
    assert "2 flights per row" in res.stdout


@pytest.mark.parametrize(("option", "value"), [("--faults", "engine,gps"), ("--methods", ",")])
def test_an_unknown_choice_is_one_line_and_exit_2(option: str, value: str) -> None:
    _bad(ff("reconfigure-detected", "--quick", option, value), option)
