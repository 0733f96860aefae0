"""The sweep's runs on a dask cluster in this process: rows equal direct runs, resume, errors.

The cluster is in-process (threads, no ports); ``tests/cli/test_sweep_cli.py`` runs
the command against a scheduler and workers started as separate processes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq

from formflight.io.scenario import parse_scenario
from formflight.metrics import summarize
from formflight.simulation.run import run
from formflight.studies import sweep as sw

NOISY = sw.parse_setting("sensor_noise.position=0.0,0.01")  # the seed draws the noise


def _table(out: Path) -> list[dict[str, Any]]:
    return pq.read_table(out / sw.TABLE).to_pylist()


def test_every_row_is_the_run_flown_directly_and_its_text_flies_it_again(
    client: Any, tmp_path: Path
) -> None:
    plan = sw.plan_sweep("step-response", [NOISY], controllers=("lqr", "smc"), seeds=(0, 1))
    progress = sw.run_sweep(plan, tmp_path, client, batch_size=3)
    assert (progress.total, progress.done, progress.failed) == (8, 8, 0)
    rows = _table(tmp_path)
    runs = plan.runs()
    assert [r["run_id"] for r in rows] == [r.run_id for r in runs]  # the grid's order
    assert not list((tmp_path / sw.PARTS).glob("*.parquet"))  # gathered
    for spec, row in zip(runs, rows, strict=True):
        direct = summarize(run(plan.scenario(spec), controller=spec.controller)).swarm
        assert row["settling_time_s"] == direct.settling_time_s
        assert row["rms_error_m"] == direct.rms_error_m
        assert row["set.sensor_noise.position"] == dict(spec.params)["sensor_noise.position"]
        assert (row["case"], row["controller"], row["seed"]) == (spec.case, spec.controller,
                                                                  spec.seed)  # fmt: skip
        again = parse_scenario(row["scenario_text"], "row")
        assert again.to_dict() == plan.scenario(spec).to_dict()
    # Noise drawn from the seed: the noisy runs differ by seed, the quiet ones do not.
    by = {
        (r["set.sensor_noise.position"], r["controller"], r["seed"]): r["rms_error_m"] for r in rows
    }
    assert by[(0.0, "lqr", 0)] == by[(0.0, "lqr", 1)]
    assert by[(0.01, "lqr", 0)] != by[(0.01, "lqr", 1)]


def test_run_again_it_does_only_the_runs_missing_from_the_table(
    client: Any, tmp_path: Path
) -> None:
    small = sw.plan_sweep("step-response", [NOISY], seeds=(0, 1))
    sw.run_sweep(small, tmp_path, client)
    before = {r["run_id"]: r["wall_s"] for r in _table(tmp_path)}
    large = sw.plan_sweep("step-response", [NOISY], seeds=(0, 1, 2))
    progress = sw.run_sweep(large, tmp_path, client)
    assert (progress.total, progress.kept_before, progress.done) == (6, 4, 2)
    rows = _table(tmp_path)
    assert sorted(r["run_id"] for r in rows) == sorted(r.run_id for r in large.runs())
    # The runs kept were not flown again: their rows are the same rows.
    assert {r["run_id"]: r["wall_s"] for r in rows if r["run_id"] in before} == before
    assert sw.run_sweep(large, tmp_path, client).kept_before == 6


def test_a_run_that_raises_is_a_row_with_its_error_and_the_others_run(
    client: Any, tmp_path: Path
) -> None:
    # Weights a million times the file's on position, attitude and rates make a design
    # that the loop cannot fly: the drone's attitude runs away, which under
    # on_divergence = "error" raises in the run itself.
    weights = sw.parse_setting(
        "controller.lqr.q_state=[10, 10, 10, 0.1, 0.1, 0.1, 100, 100, 1, 10, 10, 10],"
        "[1e6, 1e6, 1e6, 1, 1, 1, 1e6, 1e6, 1, 1e6, 1e6, 1e6]"
    )
    settings = [weights, sw.parse_setting('simulation.on_divergence="error"')]
    plan = sw.plan_sweep("step-response", settings)
    progress = sw.run_sweep(plan, tmp_path, client)
    rows = _table(tmp_path)
    assert progress.done + progress.failed == 2 and len(rows) == 2
    ok, bad = rows
    assert ok["error"] is None and np.isfinite(ok["settling_time_s"])
    assert bad["error"].startswith("DivergenceError: step-response: drone d0 diverged")
    assert bad["settling_time_s"] is None or np.isnan(bad["settling_time_s"])
    assert progress.failed == 1
