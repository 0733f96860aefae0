"""Figures of sweeps and tuning: what each draws, against the rows it was given."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from PIL import Image

from formflight.viz.sweeps import (
    importance_figure,
    save_sweep_figures,
    settling_distribution_figure,
    tuning_history_figure,
)


def rows() -> list[dict]:
    out = []
    for case in ("nominal", "mismatch"):
        for ctrl, base in (("lqr", 5.0), ("smc", 4.0)):
            for seed in range(4):
                settle = math.nan if (case, ctrl, seed) == ("mismatch", "smc", 3) else base + seed
                out.append({"case": case, "controller": ctrl, "seed": seed, "error": None,
                            "settling_time_s": settle})  # fmt: skip
    return out


def test_each_case_has_a_box_per_controller_and_cdfs_that_end_at_the_settled_share() -> None:
    fig = settling_distribution_figure(rows())
    axes = fig.axes
    assert len(axes) == 4  # two cases, box plot above the CDF
    assert [a.get_title() for a in axes[:2]] == ["nominal", "mismatch"]
    labels = [t.get_text() for t in axes[1].get_xticklabels()]
    assert labels == ["LQR-I\n4/4 settled", "SMC-PD\n3/4 settled"]
    for line in axes[3].get_lines():
        x, y = line.get_data()
        assert y[-1] == 1.0 and np.all(np.diff(x) >= 0)
    smc = [ln for ln in axes[3].get_lines() if ln.get_label() == "SMC-PD"][0]
    np.testing.assert_array_equal(smc.get_xdata(), [4.0, 5.0, 6.0])


def test_the_tuning_history_is_the_running_best_of_the_feasible_trials() -> None:
    trials = [(0, 9.0, False), (1, 7.0, True), (2, 5.0, False), (3, 6.0, True), (4, 8.0, True)]
    fig = tuning_history_figure({"lqr": trials})
    (line,) = fig.axes[0].get_lines()
    np.testing.assert_array_equal(line.get_xdata(), [1, 2, 3, 4, 5])
    np.testing.assert_array_equal(line.get_ydata(), [np.nan, 7.0, 7.0, 6.0, 6.0])


def test_the_pictures_are_written(tmp_path: Path) -> None:
    paths = save_sweep_figures(tmp_path, rows(), {"lqr": [(0, 5.0, True)]},
                               {"lqr": {"kp": 0.7, "kd": 0.3}})  # fmt: skip
    assert [p.name for p in paths] == ["settling.png", "tuning.png", "importance.png"]
    for p in paths:
        with Image.open(p) as im:
            assert im.format == "PNG" and im.size[0] > 300
    bars = [b.get_height() for b in importance_figure({"a": {"x": 0.7, "y": 0.3}}).axes[0].patches]
    assert bars == [0.7, 0.3]
