"""`formflight reconfigure-scale`: every field of every row, costs that match the instance."""

from __future__ import annotations

import json

import numpy as np
import pytest

from formflight.planning.assignment import assign, assignment_costs
from formflight.studies.scale_bench import instance
from tests.cli.test_cli import _bad, ff

FIELDS = {
    "method",
    "n",
    "dims",
    "repeats",
    "median_wall_s",
    "median_cpu_s",
    "runs_wall_s",
    "total_distance_m",
    "max_distance_m",
    "target_s",
    "meets_target",
}


def test_json_rows_have_every_field_and_the_instance_costs() -> None:
    res = ff("reconfigure-scale", "--sizes", "40,60", "--repeats", "2", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    rows = out["results"]
    assert [(r["n"], r["method"]) for r in rows] == [
        (n, m) for n in (40, 60) for m in ("distance", "time", "tps")
    ]
    for r in rows:
        assert set(r) == FIELDS
        assert len(r["runs_wall_s"]) == 2
        assert r["target_s"] is None and r["meets_target"] is None  # no target at these sizes
        p, s = instance(r["n"], 3, seed=0)
        costs = assignment_costs(p, s, assign(p, s, r["method"]))
        assert r["total_distance_m"] == pytest.approx(costs.total_distance, rel=1e-12)
        assert r["max_distance_m"] == pytest.approx(costs.max_distance, rel=1e-12)


def test_instance_is_seeded_and_flat_in_2d() -> None:
    a, b = instance(50, 3, seed=4), instance(50, 3, seed=4)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    flat = instance(50, 2, seed=4)
    assert np.all(flat[0][:, 2] == 0) and np.all(flat[1][:, 2] == 0)


@pytest.mark.parametrize(
    "args,words",
    [
        (["--sizes", "10,x"], ["--sizes", "integers"]),
        (["--sizes", "0"], ["--sizes", "positive"]),
        (["--methods", "capt"], ["--methods", "capt"]),
        (["--dims", "4"], ["--dims", "2 or 3"]),
    ],
)
def test_bad_options_are_one_line_and_exit_2(args: list[str], words: list[str]) -> None:
    _bad(ff("reconfigure-scale", *args), *words)
