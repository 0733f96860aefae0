"""`formflight reconfigure`: one planning problem in, the assignment and its costs out."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from tests.cli.test_cli import _bad, ff


def _problem(tmp_path: Path, **override: object) -> Path:
    grid = np.stack(np.meshgrid(np.arange(3.0), np.arange(3.0)), -1).reshape(-1, 2) * 1.5
    slots = grid[:8] * 1.1 + [0.2, -0.1]
    data = {"positions": grid.tolist(), "slots": slots.tolist(), "failed": [4]} | override
    path = tmp_path / "problem.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize("method", ["distance", "time", "capt", "tps"])
def test_json_reports_a_valid_assignment_and_its_costs(tmp_path: Path, method: str) -> None:
    path = _problem(tmp_path)
    res = ff("reconfigure", str(path), "--method", method, "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    drones = [a["drone"] for a in out["assignment"]]
    slots = [a["slot"] for a in out["assignment"]]
    assert drones == [0, 1, 2, 3, 5, 6, 7, 8]  # drone 4 failed
    assert sorted(set(slots)) == sorted(slots)
    data = json.loads(path.read_text())
    p = np.array(data["positions"])[drones]
    s = np.array(data["slots"])
    moves = np.linalg.norm(s[slots] - p, axis=1)
    assert out["total_distance_m"] == pytest.approx(moves.sum())
    assert out["max_distance_m"] == pytest.approx(moves.max())
    if method == "distance":  # the least total over every one-to-one choice (8! of them)
        best = min(
            np.linalg.norm(s[list(perm)] - p, axis=1).sum()
            for perm in itertools.permutations(range(8))
        )
        assert out["total_distance_m"] == pytest.approx(best)


@pytest.mark.parametrize(
    ("override", "words"),
    [
        ({"slots": [[0.0, 0.0]]}, ["slots", "1 slots for 8 surviving drones"]),
        ({"failed": [9]}, ["failed", "index 9 is not a drone"]),
        ({"failed": [1, 1]}, ["failed", "listed twice"]),
        ({"positions": [[0.0, "a"]]}, ["positions[0][1]"]),
        ({"extra": 1}, ["extra"]),
    ],
)
def test_bad_problem_files(tmp_path: Path, override: dict, words: list[str]) -> None:
    _bad(ff("reconfigure", str(_problem(tmp_path, **override))), "problem.json", *words)


def test_syntax_errors_missing_files_and_unknown_methods(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    _bad(ff("reconfigure", str(bad)), "bad.json", "JSON syntax error")
    _bad(ff("reconfigure", str(tmp_path / "none.json")), "none.json", "no such file")
    _bad(ff("reconfigure", str(_problem(tmp_path)), "--method", "magic"), "--method", "magic")
