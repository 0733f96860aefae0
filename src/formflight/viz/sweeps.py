"""Figures of sweeps and tuning studies (docs/studies.md): distributions, history, importances.

Each function takes plain rows (a sweep table's, ``studies.sweep.read_rows``) or
numbers, and returns a matplotlib ``Figure``; :func:`save_sweep_figures` writes them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from formflight.viz.figures import new_figure, save_png
from formflight.viz.studies import CONTROLLER_COLOUR, CONTROLLER_LABEL


def _settle(rows: Sequence[Mapping[str, Any]], case: str, ctrl: str) -> np.ndarray:
    mine = [r for r in rows if r["case"] == case and r["controller"] == ctrl]
    vals = [r.get("settling_time_s") for r in mine if r.get("error") is None]
    return np.array([v for v in vals if v is not None and math.isfinite(v)], dtype=float)


def settling_distribution_figure(rows: Sequence[Mapping[str, Any]]) -> Figure:
    """Per case: a box plot of swarm settling time per controller, and their empirical CDFs.

    Runs that did not settle are left out of both, and counted in the box plot's label.
    """
    cases = list(dict.fromkeys(r["case"] for r in rows))
    ctrls = list(dict.fromkeys(r["controller"] for r in rows))
    fig = new_figure(4.2 * len(cases), 6.4)
    axes = fig.subplots(2, len(cases), squeeze=False)
    for k, case in enumerate(cases):
        box, cdf = axes[0, k], axes[1, k]
        data = [_settle(rows, case, c) for c in ctrls]
        total = [sum(1 for r in rows if r["case"] == case and r["controller"] == c) for c in ctrls]
        labels = [f"{CONTROLLER_LABEL.get(c, c)}\n{d.size}/{n} settled"
                  for c, d, n in zip(ctrls, data, total, strict=True)]  # fmt: skip
        parts = box.boxplot([d if d.size else [math.nan] for d in data], patch_artist=True)
        box.set_xticks(range(1, len(ctrls) + 1), labels)
        for patch, c in zip(parts["boxes"], ctrls, strict=True):
            patch.set_facecolor(CONTROLLER_COLOUR.get(c, "tab:gray"))
            patch.set_alpha(0.5)
        box.set_title(case)
        box.set_ylabel("swarm settling time [s]")
        for c, d in zip(ctrls, data, strict=True):
            if d.size:
                x = np.sort(d)
                cdf.step(x, np.arange(1, x.size + 1) / x.size, where="post",
                         color=CONTROLLER_COLOUR.get(c, "tab:gray"),
                         label=CONTROLLER_LABEL.get(c, c))  # fmt: skip
        cdf.set_xlabel("swarm settling time [s]")
        cdf.set_ylabel("share of seeds settled by then")
        cdf.set_ylim(0, 1.02)
        cdf.grid(alpha=0.3)
        cdf.legend(loc="lower right")
    return fig


def tuning_history_figure(histories: Mapping[str, Sequence[tuple[int, float, bool]]]) -> Figure:
    """Best feasible value over trials, one line per study.

    ``histories``: per study label, its trials as ``(number, value, feasible)``.
    """
    fig = new_figure(7.0, 4.0)
    ax = fig.subplots()
    for label, trials in histories.items():
        best, xs, ys = math.inf, [], []
        for number, value, feasible in sorted(trials):
            if feasible and value < best:
                best = value
            xs.append(number + 1)
            ys.append(best if math.isfinite(best) else math.nan)
        ax.step(xs, ys, where="post", label=label)
    ax.set_xlabel("trials finished")
    ax.set_ylabel("best feasible settling time [s]")
    ax.grid(alpha=0.3)
    ax.legend()
    return fig


def importance_figure(importances: Mapping[str, Mapping[str, float]]) -> Figure:
    """Parameter importances (optuna's), one group of bars per study."""
    fig = new_figure(7.0, 3.6)
    ax = fig.subplots()
    labels = list(importances)
    width = 0.8 / max(max((len(v) for v in importances.values()), default=1), 1)
    for k, label in enumerate(labels):
        names = list(importances[label])
        for j, name in enumerate(names):
            x = k + (j - (len(names) - 1) / 2) * width
            bar = ax.bar(x, importances[label][name], width * 0.9, color=f"C{j}")
            ax.bar_label(bar, [name], rotation=90, padding=2, fontsize=8)
    ax.set_xticks(range(len(labels)), labels)
    ax.set_ylabel("importance (PED-ANOVA, share)")
    ax.set_ylim(0, 1.25)
    return fig


def save_sweep_figures(
    folder: Path,
    rows: Sequence[Mapping[str, Any]],
    histories: Mapping[str, Sequence[tuple[int, float, bool]]] | None = None,
    importances: Mapping[str, Mapping[str, float]] | None = None,
) -> list[Path]:
    """Write ``settling.png`` (and ``tuning.png``, ``importance.png`` when given)."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = [save_png(settling_distribution_figure(rows), folder / "settling.png")]
    if histories:
        paths.append(save_png(tuning_history_figure(histories), folder / "tuning.png"))
    if importances:
        paths.append(save_png(importance_figure(importances), folder / "importance.png"))
    return paths
