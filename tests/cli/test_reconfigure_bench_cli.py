"""`formflight reconfigure-benchmark`: JSON rows with every field, lambda study, findings, table."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from formflight.cli.main import app
from formflight.studies import reconfigure_bench as rb
from tests.cli.test_cli import ff
from tests.simulation.test_reconfigure_bench import FIELDS, SMALL


@pytest.fixture
def small(monkeypatch: pytest.MonkeyPatch) -> None:
    # The quick benchmark, one swarm smaller still: the command's code path, a test's budget.
    monkeypatch.setattr(rb, "QUICK_SWARMS", SMALL)


def test_json(small: None) -> None:
    res = CliRunner().invoke(app, ["reconfigure-benchmark", "--quick", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert len(out["results"]) == 2 * 4
    for row in out["results"]:
        assert list(row) == FIELDS
    assert [(p["variation"], p["method"]) for p in out["plans"]] == [
        (r["variation"], r["method"]) for r in out["results"]
    ]
    assert {r["lam"] for r in out["lambda_study"]} == set(rb.LAMBDAS)
    assert all(isinstance(f["holds"], bool) and f["evidence"] for f in out["findings"])


def test_table(small: None) -> None:
    res = CliRunner().invoke(app, ["reconfigure-benchmark", "--quick"])
    assert res.exit_code == 0, res.output
    for word in ("grid-3x3", "clustered", "scattered", "tps", "lambda 10", "holds"):
        assert word in res.stdout


def test_bad_seed_is_one_line_exit_2() -> None:
    res = ff("reconfigure-benchmark", "--seed", "-1")
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
