"""Figures of the thesis's studies: the controller comparison and the reconfiguration benchmark.

Each function takes the study's rows (the library's own result types) and
returns a matplotlib ``Figure``; the report writes them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from formflight.planning.assignment import assign
from formflight.viz.figures import new_figure

if TYPE_CHECKING:  # viz draws the studies' rows and never imports (or runs) the studies
    from formflight.studies.compare import Run
    from formflight.studies.reconfigure_bench import BenchmarkRow, Instance

CONTROLLER_LABEL = {"lqr": "LQR-I", "smc": "SMC-PD"}
CONTROLLER_COLOUR = {"lqr": "tab:blue", "smc": "tab:orange"}
METHOD_COLOUR = {
    "distance": "tab:blue",
    "time": "tab:orange",
    "capt": "tab:green",
    "tps": "tab:red",
}


def settling_bars_figure(runs: Sequence[Run], scenario: str) -> Figure:
    """Grouped bars per case: swarm and mean per-drone settling time, one bar per controller.

    A run that never settles has no bar and is labelled "never settled".
    """
    cases = list(dict.fromkeys(r.case for r in runs))
    controllers = list(dict.fromkeys(r.controller for r in runs))
    by = {(r.case, r.controller): r.metrics["swarm"] for r in runs}
    fig = new_figure(9.0, 4.0)
    axes = fig.subplots(1, 2, sharey=True)
    width = 0.8 / len(controllers)
    x = np.arange(len(cases))
    for ax, key, what in zip(
        axes,
        ("settling_time_s", "mean_settling_time_s"),
        ("swarm settling time", "mean per-drone settling time"),
        strict=True,
    ):
        for j, ctrl in enumerate(controllers):
            values = [by[(case, ctrl)].get(key) for case in cases]
            heights = [math.nan if v is None else v for v in values]
            pos = x + (j - (len(controllers) - 1) / 2) * width
            bars = ax.bar(
                pos,
                heights,
                width,
                label=CONTROLLER_LABEL.get(ctrl, ctrl),
                color=CONTROLLER_COLOUR.get(ctrl),
            )
            ax.bar_label(bars, labels=[_label(v) for v in values], fontsize=7, padding=2)
            for p, v in zip(pos, values, strict=True):
                if v is None:  # no bar to label: say so where it would stand
                    ax.text(
                        p,
                        0.2,
                        "never settled",
                        rotation=90,
                        ha="center",
                        va="bottom",
                        fontsize=8,
                        color=CONTROLLER_COLOUR.get(ctrl),
                    )
        ax.set_xticks(x, cases)
        ax.set_xlabel("case")
        ax.set_title(what, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("time [s]")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{scenario}: settling time (2 % band), LQR-I vs SMC-PD", fontsize=11)
    return fig


def _label(v: float | None) -> str:
    return "" if v is None else f"{v:.2f}"


def benchmark_bars_figure(rows: Sequence[BenchmarkRow]) -> Figure:
    """Per run (swarm, failure set): total distance, rotor energy and compute time per method."""
    runs = list(dict.fromkeys((r.swarm, r.variation) for r in rows))
    methods = list(dict.fromkeys(r.method for r in rows))
    by = {(r.swarm, r.variation, r.method): r for r in rows}
    fig = new_figure(11.0, 8.5)
    axes = fig.subplots(3, 1, sharex=True)
    width = 0.8 / len(methods)
    x = np.arange(len(runs))
    panels = (
        ("total_distance_m", 1.0, "total distance [m]", False),
        ("rotor_energy_j", 1e-3, "rotor energy [kJ]", False),
        ("compute_time_s", 1e3, "compute time [ms] (log)", True),
    )
    for ax, (field, scale, label, log) in zip(axes, panels, strict=True):
        for j, method in enumerate(methods):
            values = [getattr(by[(s, v, method)], field) * scale for s, v in runs]
            pos = x + (j - (len(methods) - 1) / 2) * width
            ax.bar(pos, values, width, label=method, color=METHOD_COLOUR.get(method))
        ax.set_ylabel(label)
        if log:
            ax.set_yscale("log")
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8, ncols=len(methods), loc="upper left", title="method")
    axes[-1].set_xticks(x, [f"{s}\n{v}" for s, v in runs], fontsize=8)
    axes[-1].set_xlabel("swarm and failure set")
    fig.suptitle("Reconfiguration benchmark: distance, energy and compute time per method")
    return fig


def assignment_figure(instance: Instance, methods: Sequence[str]) -> Figure:
    """One panel per method: failed drones, survivors, new slots, and an arrow per assignment.

    Top view (x, y); a 3D swarm is projected.
    """
    cols = 2 if len(methods) > 1 else 1
    rows = -(-len(methods) // cols)
    fig = new_figure(5.0 * cols, 4.6 * rows)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    start, slots = instance.survivors, instance.slots
    failed = instance.positions[instance.failed]
    for ax, method in zip(axes, methods, strict=False):
        goal = slots[assign(start, slots, method)]  # type: ignore[arg-type]  # a METHODS name
        total = float(np.linalg.norm(goal - start, axis=1).sum())
        longest = float(np.linalg.norm(goal - start, axis=1).max())
        ax.scatter(failed[:, 0], failed[:, 1], marker="x", color="tab:red", s=60, lw=2)
        ax.scatter(start[:, 0], start[:, 1], color="0.35", s=22)
        ax.scatter(slots[:, 0], slots[:, 1], facecolors="none", edgecolors="tab:green", s=70)
        for a, b in zip(start, goal, strict=True):
            ax.annotate(
                "",
                xy=(b[0], b[1]),
                xytext=(a[0], a[1]),
                arrowprops={"arrowstyle": "->", "color": METHOD_COLOUR.get(method), "lw": 1.2},
            )
        ax.set_title(f"{method}: total {total:.2f} m, longest {longest:.2f} m", fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(alpha=0.3)
    for ax in axes[len(methods) :]:
        ax.set_visible(False)
    fig.legend(
        handles=[
            Line2D([], [], ls="", marker="x", color="tab:red", mew=2, label="failed drone"),
            Line2D([], [], ls="", marker="o", color="0.35", label="survivor"),
            Line2D([], [], ls="", marker="o", mfc="none", mec="tab:green", ms=9, label="new slot"),
            Line2D([], [], color="0.3", marker=">", label="assignment"),
        ],
        loc="outside lower center",
        ncols=4,
        fontsize=8,
    )
    fig.suptitle(
        f"Assignments, {instance.swarm} ({instance.variation} failures, "
        f"{len(instance.failed)} of {len(instance.positions)} drones lost)",
        fontsize=11,
    )
    return fig


def touchdown_figure(
    drone_ids: Sequence[str],
    speed: np.ndarray,
    title: str,
    landed: np.ndarray | None = None,
    limit: float | None = None,
) -> Figure:
    """Bar per drone of its touchdown speed [m/s] (absolute; "none": no contact).

    ``landed`` (N,) bool colours soft landings green and the rest (crashes) red.
    """
    fig = new_figure(8.0, 3.8)
    ax = fig.add_subplot()
    v = np.abs(np.asarray(speed, dtype=float))
    x = np.arange(len(drone_ids))
    colour = (
        ["tab:blue"] * len(v)
        if landed is None
        else ["tab:green" if ok else "tab:red" for ok in np.asarray(landed, dtype=bool)]
    )
    bars = ax.bar(x, np.where(np.isfinite(v), v, 0.0), color=colour)
    ax.bar_label(
        bars, labels=[f"{s:.2f}" if np.isfinite(s) else "none" for s in v], fontsize=7, padding=2
    )
    handles = []
    if landed is not None:
        handles += [
            Line2D([], [], lw=6, color="tab:green", label="landed"),
            Line2D([], [], lw=6, color="tab:red", label="crashed"),
        ]
    if limit is not None:
        handles.append(ax.axhline(limit, color="tab:red", ls="--", label=f"limit {limit:g} m/s"))
    if handles:
        ax.legend(handles=handles, fontsize=8)
    ax.set_xticks(x, list(drone_ids))
    ax.set_xlabel("drone")
    ax.set_ylabel("touchdown speed, normal to the surface [m/s]")
    ax.grid(axis="y", alpha=0.3)
    ax.set_title(title, fontsize=10)
    return fig
