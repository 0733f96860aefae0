"""Figures of the links study (``formflight.studies.links``): where each scenario breaks.

Each function takes the study's judged runs or heartbeat rows and returns a
matplotlib ``Figure``; :func:`save_links_figures` writes them. A cell of the
grid is green where every criterion holds and otherwise carries the letters
of the criteria that fail (C collision, S settling lost, T touchdown,
A false alarm, M fault missed), darker the more fail.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from formflight.viz.figures import new_figure, save_png

if TYPE_CHECKING:  # viz draws the study's rows and never imports (or runs) the study
    from formflight.studies.links import HeartbeatRow, Judged, LinksStudy

# Cell colours by the number of failed criteria: none, one, two, three or more.
_CELL = ListedColormap(["#b7e4b0", "#f8d28a", "#f09a6c", "#c8452f"])
_LEGEND = (
    "C collision, S settling lost, T touchdown > 0.3 m/s or not landed, "
    "A false alarm, M fault missed"
)


def _cells(ax: Axes, letters: np.ndarray, xlabels: Sequence[str], ylabels: Sequence[str]) -> None:
    """Draw a matrix of cells: ``letters[i, j]`` a string, None where not flown."""
    count = np.array(
        [[math.nan if s is None else min(len(s), 3) for s in row] for row in letters], float
    )
    ax.imshow(count, cmap=_CELL, vmin=-0.5, vmax=3.5, aspect="auto", origin="lower")
    for i, row in enumerate(letters):
        for j, s in enumerate(row):
            if s is not None:
                ax.text(j, i, s or "ok", ha="center", va="center", fontsize=7)
    ax.set_xticks(range(len(xlabels)), xlabels, fontsize=7)
    ax.set_yticks(range(len(ylabels)), ylabels, fontsize=7)
    ax.set_xticks(np.arange(-0.5, len(xlabels)), minor=True)
    ax.set_yticks(np.arange(-0.5, len(ylabels)), minor=True)
    ax.grid(which="minor", color="white", lw=1.5)
    ax.tick_params(which="minor", length=0)


def _legend(fig: Figure) -> None:
    fig.legend(
        handles=[
            Patch(color=_CELL(k), label=t)
            for k, t in enumerate(("all hold", "1 fails", "2 fail", "3+ fail"))
        ],
        loc="outside lower center",
        ncols=4,
        fontsize=8,
        title=_LEGEND,
        title_fontsize=8,
    )


def grid_figure(judged: Sequence[Judged], subjects: Sequence[str]) -> Figure:
    """One row of panels per subject: delay x independent loss, delay x bursty loss.

    Cells are the runs at each (delay, mean loss); zero loss is in both panels.
    """
    pts = [j.outcome.point for j in judged if j.outcome.point is not None]
    grid_pts = [p for p in pts if p.range is None]
    delays = sorted({p.delay for p in grid_pts})
    losses = sorted({p.loss for p in grid_pts})
    kinds = [False] + ([True] if any(p.bursty for p in grid_pts) else [])
    fig = new_figure(4.2 * len(kinds) + 0.6, 2.1 * len(subjects) + 1.4)
    axes = np.atleast_2d(fig.subplots(len(subjects), len(kinds), squeeze=False))
    for r, subject in enumerate(subjects):
        for c, bursty in enumerate(kinds):
            cell = np.full((len(losses), len(delays)), None, dtype=object)
            for j in judged:
                p = j.outcome.point
                if j.outcome.subject != subject or p is None or p.range is not None:
                    continue
                if p.loss > 0.0 and p.bursty != bursty:
                    continue
                cell[losses.index(p.loss), delays.index(p.delay)] = j.letters
            ax = axes[r, c]
            _cells(ax, cell, [f"{d:g}" for d in delays], [f"{x:g}" for x in losses])
            kind = "bursty (Gilbert-Elliott)" if bursty else "independent"
            ax.set_title(f"{subject}: {kind} loss", fontsize=9)
            ax.set_ylabel("mean loss", fontsize=8)
            if r == len(subjects) - 1:
                ax.set_xlabel("delay [s]", fontsize=8)
    _legend(fig)
    fig.suptitle("Where it breaks: delay x loss", fontsize=11)
    return fig


def range_figure(judged: Sequence[Judged], subjects: Sequence[str]) -> Figure:
    """One row per subject over the radio ranges flown (no delay, no loss), longest first."""
    ranges = sorted(
        {
            j.outcome.point.range
            for j in judged
            if j.outcome.point is not None and j.outcome.point.range is not None
        },
        reverse=True,
    )
    cell = np.full((len(subjects), len(ranges) + 1), None, dtype=object)
    for j in judged:
        p = j.outcome.point
        if p is None or p.delay != 0.0 or p.loss != 0.0 or p.jitter:
            continue
        col = 0 if p.range is None else ranges.index(p.range) + 1
        cell[subjects.index(j.outcome.subject), col] = j.letters
    # Wide enough for the legend below and the subjects' names beside the cells.
    fig = new_figure(max(8.0, 2.6 + 0.7 * (len(ranges) + 1)), 1.9 + 0.45 * len(subjects))
    ax = fig.add_subplot()
    _cells(ax, cell, ["none", *(f"{r:g}" for r in ranges)], list(subjects))
    ax.invert_yaxis()  # subjects top to bottom, as listed
    ax.set_xlabel("radio range [m] (hard edge; no delay, no loss)", fontsize=8)
    _legend(fig)
    fig.suptitle("Where it breaks: range", fontsize=11)
    return fig


def heartbeat_figure(rows: Sequence[HeartbeatRow]) -> Figure:
    """False alarms per drone-hour against the heartbeat timeout; detection delays.

    Left: the runs without a fault (every detection false), the rate with its
    one-sided 95 % upper bound as a bar above it. Right: each fault run's
    detection delay (dots), with the timeout itself dashed.
    """
    fig = new_figure(10.0, 4.0)
    left, right = fig.subplots(1, 2)
    series = list(dict.fromkeys((r.bursty, r.loss) for r in rows))
    colours = {s: f"C{k}" for k, s in enumerate(series)}
    timeouts = sorted({r.timeout_s for r in rows})
    offset = {s: (k - (len(series) - 1) / 2) * 0.04 for k, s in enumerate(series)}
    for s in series:
        bursty, loss = s
        label = f"{loss:g} {'bursty' if bursty else 'independent'}"
        mine = sorted((r for r in rows if (r.bursty, r.loss) == s and not r.fault), key=_t)
        if mine:
            x = np.array([r.timeout_s for r in mine]) + offset[s]
            rate = np.array([r.per_drone_hour for r in mine])
            upper = np.array([r.per_drone_hour_upper95 for r in mine])
            left.errorbar(
                x,
                rate,
                yerr=[np.zeros_like(rate), upper - rate],
                color=colours[s],
                marker="o",
                capsize=3,
                label=label,
            )
        faulty = [r for r in rows if (r.bursty, r.loss) == s and r.fault]
        for r in faulty:
            xs = np.full(len(r.delays_s), r.timeout_s + offset[s])
            right.scatter(xs, r.delays_s, color=colours[s], s=14, alpha=0.7)
            if r.missed:
                right.annotate(
                    f"{r.missed} missed",
                    (r.timeout_s + offset[s], r.timeout_s),
                    fontsize=7,
                    color=colours[s],
                    rotation=90,
                    va="bottom",
                )
        if faulty:
            right.scatter([], [], color=colours[s], s=14, label=label)
    left.set_xticks(timeouts, [f"{t:g}" for t in timeouts])
    left.set_xlabel("heartbeat timeout [s]")
    left.set_ylabel("false alarms per drone-hour")
    left.set_title("healthy drones declared dead (no fault); bars: 95 % upper bound", fontsize=10)
    left.set_ylim(bottom=0.0)
    left.grid(alpha=0.3)
    if series:
        left.legend(fontsize=8, title="mean loss", title_fontsize=8, loc="center")
    right.plot(timeouts, timeouts, ls="--", color="0.5", lw=1, label="the timeout")
    right.set_xticks(timeouts, [f"{t:g}" for t in timeouts])
    right.set_xlabel("heartbeat timeout [s]")
    right.set_ylabel("detection delay [s]")
    right.set_title("radio failure: time to declare the drone silent", fontsize=10)
    right.grid(alpha=0.3)
    right.legend(fontsize=8)
    fig.suptitle("Heartbeats under loss (radio-failure's tree, 20 ms delay + jitter)", fontsize=11)
    return fig


def _t(r: HeartbeatRow) -> float:
    return r.timeout_s


def save_links_figures(study: LinksStudy, folder: Path) -> list[Path]:
    """Write the study's figures into ``folder`` (each through a temporary name); their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    subjects = [s.label for s in study.subjects]
    paths = [save_png(grid_figure(study.judged, subjects), folder / "links_grid.png")]
    if study.grid.ranges:
        paths.append(save_png(range_figure(study.judged, subjects), folder / "links_range.png"))
    if study.heartbeat_rows:
        paths.append(
            save_png(heartbeat_figure(study.heartbeat_rows), folder / "links_heartbeat.png")
        )
    return paths
