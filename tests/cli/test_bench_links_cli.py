"""`formflight bench --communication lossy`: both runs and their ratio; bad values refused."""

from __future__ import annotations

import json

from tests.cli.test_cli import _bad, ff


def test_bench_lossy_json_has_both_runs_and_their_ratio() -> None:
    res = ff("bench", "--json", "--sizes", "4", "--repeats", "1", "--communication", "lossy")
    assert res.returncode == 0, res.stderr
    payload = json.loads(res.stdout)
    assert payload["communication"] == "lossy" and payload["links"]["loss"] == 0.1
    (row,) = payload["results"]
    assert row["n_drones"] == row["perfect"]["n_drones"] == row["lossy"]["n_drones"] == 4
    # The ratio is the two medians' (one run each here), as the definition says.
    assert row["ratio"] == row["lossy"]["drone_steps_per_s"] / row["perfect"]["drone_steps_per_s"]
    for part in (row["perfect"], row["lossy"]):
        steps = part["n_drones"] * round(part["duration_s"] / part["dt_s"])
        assert part["drone_steps_per_s"] == steps / part["median_wall_s"]


def test_bench_rejects_an_unknown_communication() -> None:
    _bad(ff("bench", "--communication", "noisy"), "--communication", "noisy")
