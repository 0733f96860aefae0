"""PNG plots of one run: trajectories, tracking, separation, rotor thrusts.

Each ``*_figure`` function takes a ``SimResult`` and returns a matplotlib
``Figure``; ``plot_result`` writes them all. Every time axis carries the
run's events (wind spans shaded, failures, touchdowns and crashes as dotted
lines). See ``docs/report.md`` for what each plot shows.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from mpl_toolkits.mplot3d import Axes3D

from formflight.dynamics.deck import DS_Z
from formflight.errors import InvalidArgumentError
from formflight.metrics.separation import separation_over_time
from formflight.result import LANDED, SimResult
from formflight.viz.figures import drone_colours, mark_events, new_figure, save_png
from formflight.viz.runinfo import RunInfo, featured_drones, run_info

# Above this many drones, per-drone lines give way to swarm statistics.
MAX_LINES = 12
# Trajectories drawn in 3D at most (every drone appears in the snapshots).
MAX_TRAJECTORIES = 60
SNAPSHOTS = 4
MAX_XY_ASPECT = 3.0


def trajectories_figure(result: SimResult, info: RunInfo | None = None) -> Figure:
    """3D paths of the drones, with the formation (tree edges) drawn at a few instants."""
    info = info or run_info(result)
    pos = result.positions
    n = result.n_drones
    colours = drone_colours(n)
    fig = new_figure(7.5, 6.0)
    ax = fig.add_subplot(projection="3d")
    for i in range(min(n, MAX_TRAJECTORIES)):
        label = result.drone_ids[i] if n <= MAX_LINES else None
        ax.plot(*pos[:, i].T, color=colours[i], lw=1.0, label=label)
    edges = info.edges()
    snaps = snapshot_indices(result.time)
    for k, shade in zip(snaps, np.linspace(0.35, 0.9, len(snaps)), strict=True):
        p = pos[k]
        ax.scatter(*p.T, color=colours, s=14, depthshade=False, edgecolors="k", linewidths=0.3)
        for a, b in info.edges(float(result.time[k])):
            ax.plot(*p[[a, b]].T, color=str(1.0 - shade), lw=0.9)
        # The time label sits by the drone in the leader's slot (after a leader failure,
        # the promoted one), or by the highest drone without a formation.
        top = int(np.nanargmax(p[:, 2]))
        if info.parent is not None:
            leader = int(info.holders(float(result.time[k]))[int(np.argmin(info.depth))])
            top = leader if leader >= 0 else top
        ax.text(*p[top] + [0.0, 0.0, 0.35], f"{result.time[k]:.0f} s", fontsize=8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z (altitude) [m]")
    _equal_xy(ax, pos)
    what = "formation tree" if len(edges) else "positions"
    ax.set_title(f"{_name(result)}: 3D trajectories, {what} at {SNAPSHOTS} instants", fontsize=10)
    if n <= MAX_LINES:
        handles, _ = ax.get_legend_handles_labels()
        if len(edges):
            handles.append(Line2D([], [], color="0.4", label="parent-child link"))
        ax.legend(handles=handles, fontsize=7, loc="upper left", ncols=2)
    return fig


def position_figure(result: SimResult, info: RunInfo | None = None) -> Figure:
    """Position (solid) against setpoint (dashed) over time, per axis, for featured drones."""
    info = info or run_info(result)
    drones = featured_drones(info, result.n_drones)
    colours = drone_colours(result.n_drones)
    fig = new_figure(8.0, 7.0)
    axes = fig.subplots(3, 1, sharex=True)
    t = result.time
    for row, (ax, name) in enumerate(zip(axes, ("x", "y", "z (altitude)"), strict=True)):
        for i in drones:
            ax.plot(t, result.positions[:, i, row], color=colours[i], lw=1.2)
            ax.plot(t, result.position_setpoints[:, i, row], color=colours[i], lw=1.0, ls="--")
        ax.set_ylabel(f"{name} [m]")
        ax.grid(alpha=0.3)
        events = mark_events(ax, info, result.drone_ids)
    axes[-1].set_xlabel("time [s]")
    handles = [Line2D([], [], color=colours[i], label=result.drone_ids[i]) for i in drones]
    handles += [
        Line2D([], [], color="k", label="position"),
        Line2D([], [], color="k", ls="--", label="setpoint"),
    ]
    fig.legend(handles=handles + events, loc="outside right upper", fontsize=8)
    fig.suptitle(f"{_name(result)}: position and setpoint", fontsize=11)
    return fig


def tracking_error(result: SimResult) -> np.ndarray:
    """Distance of each drone from its position setpoint ``(T, N)`` [m]."""
    return np.linalg.norm(result.positions - result.position_setpoints, axis=-1)


def tracking_error_figure(result: SimResult, info: RunInfo | None = None) -> Figure:
    """Tracking error over time: every drone of a small swarm, else median, 90 % and max."""
    info = info or run_info(result)
    err = tracking_error(result)
    t = result.time
    fig = new_figure(8.0, 4.2)
    ax = fig.add_subplot()
    _per_drone_lines(ax, result, t, err, (
        ("max over drones", "tab:red", lambda v: np.nanmax(v, axis=1)),
        ("90 %", "tab:orange", lambda v: np.nanpercentile(v, 90, axis=1)),
        ("median", "tab:blue", lambda v: np.nanmedian(v, axis=1)),
    ))  # fmt: skip
    _finish_time_axis(fig, ax, result, info, "|position - setpoint| [m]", "tracking error")
    return fig


def separation_figure(result: SimResult, info: RunInfo | None = None) -> Figure:
    """Least distance between any two drones over time, with the safe and collision distances."""
    info = info or run_info(result)
    sep = separation_over_time(result.positions)
    fig = new_figure(8.0, 4.2)
    ax = fig.add_subplot()
    ax.plot(
        result.time,
        np.where(np.isfinite(sep), sep, np.nan),
        color="tab:blue",
        lw=1.2,
        label=f"min separation (least {np.min(sep, initial=np.inf):.2f} m)",
    )
    if info.safe_distance is not None:
        ax.axhline(
            info.safe_distance,
            color="tab:orange",
            ls="--",
            lw=1.0,
            label=f"safe travel distance {info.safe_distance:g} m",
        )
    ax.axhline(
        info.collision_distance,
        color="tab:red",
        ls="-",
        lw=1.0,
        label=f"collision distance {info.collision_distance:g} m",
    )
    ax.set_ylim(bottom=0.0)
    _finish_time_axis(
        fig, ax, result, info, "min distance between drones [m]", "inter-drone separation"
    )
    return fig


def thrust_figure(result: SimResult, info: RunInfo | None = None) -> Figure:
    """Delivered rotor thrusts of featured drones, with the limits ``0`` and ``T_max``."""
    info = info or run_info(result)
    drones = featured_drones(info, result.n_drones)
    cols = 1 if len(drones) == 1 else 2
    rows = -(-len(drones) // cols)
    fig = new_figure(8.5, 2.6 * rows + 0.8)
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, squeeze=False)).ravel()
    t = result.time
    for ax, i in zip(axes, drones, strict=False):
        for r in range(result.rotor_thrusts.shape[-1]):
            ax.plot(t, result.rotor_thrusts[:, i, r], lw=0.9, label=f"rotor {r + 1}")
        t_max = result.plant[i].max_rotor_thrust
        ax.axhline(t_max, color="tab:red", ls="--", lw=1.0, label=f"limit T_max {t_max:g} N")
        ax.axhline(0.0, color="0.3", ls="--", lw=0.8, label="limit 0 N")
        events = mark_events(ax, info, result.drone_ids)
        ax.set_title(f"drone {result.drone_ids[i]}", fontsize=9)
        ax.set_ylabel("thrust [N]")
        ax.grid(alpha=0.3)
    for ax in axes[len(drones) :]:
        ax.set_visible(False)
    for ax in axes[-cols:]:
        ax.set_xlabel("time [s]")
    handles, _ = axes[0].get_legend_handles_labels()
    fig.legend(handles=handles + events, loc="outside right upper", fontsize=8)
    fig.suptitle(f"{_name(result)}: rotor thrusts", fontsize=11)
    return fig


def reformation_figure(result: SimResult, info: RunInfo | None = None) -> Figure:
    """Top view of the formation before the first rotor failure and at the end, moves drawn.

    Positions are relative to the drone in the leader's slot at each instant
    (the promoted drone after a leader failure; the mean of the drones that
    never failed if that slot is empty), so the shape is compared, not the
    swarm's travel. Needs a ``rotor_failure`` event.
    """
    info = info or run_info(result)
    failures = [e for e in result.events if e.kind == "rotor_failure"]
    if not failures:
        raise InvalidArgumentError("reformation_figure: the run has no rotor failure")
    k0 = int(np.searchsorted(result.time, failures[0].time, side="right")) - 1
    broken = np.zeros(result.n_drones, dtype=bool)
    broken[[e.drone for e in failures if 0 <= e.drone < result.n_drones]] = True
    root = int(np.argmin(info.depth))
    pos = result.positions

    def shape(k: int) -> np.ndarray:
        # Just before the failure every slot is still held by its t = 0 drone.
        leader = root if k == k0 else int(info.holders(float(result.time[k]))[root])
        ref = pos[k, leader] if leader >= 0 else pos[k, ~broken].mean(axis=0)
        return pos[k] - ref

    before, after = shape(k0), shape(len(result.time) - 1)
    colours = drone_colours(result.n_drones)
    fig = new_figure(7.5, 6.0)
    ax = fig.add_subplot()
    # The file's tree: before the first failure no slot has moved. (The tree flown at
    # time[k0], the failure's own instant, has already dropped the failed drone's links.)
    for a, b in info.edges():
        ax.plot(*before[[a, b], :2].T, color="0.75", lw=2.5, zorder=1)
    for a, b in info.edges(float(result.time[-1])):
        ax.plot(*after[[a, b], :2].T, color="0.25", lw=0.9, zorder=1)
    ax.scatter(before[:, 0], before[:, 1], s=90, facecolors="none", edgecolors="0.45", zorder=2)
    ok = ~broken
    ax.scatter(
        after[ok, 0], after[ok, 1], s=40, color=colours[ok], edgecolors="k", lw=0.4, zorder=3
    )
    ax.scatter(
        before[broken, 0], before[broken, 1], s=110, marker="x", color="tab:red", lw=2.5, zorder=4
    )
    moved = ok & (np.linalg.norm(after - before, axis=1) > 0.1)
    for m in np.flatnonzero(moved):
        ax.annotate(
            "",
            xy=(after[m, 0], after[m, 1]),
            xytext=(before[m, 0], before[m, 1]),
            arrowprops={"arrowstyle": "->", "color": colours[m], "lw": 1.6},
            zorder=5,
        )
    for i, name in enumerate(result.drone_ids):
        ax.annotate(
            name,
            (before[i, 0], before[i, 1]),
            xytext=(6, 6),
            textcoords="offset points",
            fontsize=8,
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x relative to the leader [m]")
    ax.set_ylabel("y relative to the leader [m]")
    ax.grid(alpha=0.3)
    ax.legend(
        handles=[
            Line2D(
                [],
                [],
                ls="",
                marker="o",
                mfc="none",
                mec="0.45",
                ms=9,
                label=f"before ({result.time[k0]:.1f} s)",
            ),
            Line2D([], [], ls="-", color="0.75", lw=2.5, label="tree before"),
            Line2D([], [], ls="-", color="0.25", lw=0.9, label="tree after"),
            Line2D(
                [], [], ls="", marker="o", color="0.3", label=f"after ({result.time[-1]:.1f} s)"
            ),
            Line2D([], [], ls="", marker="x", color="tab:red", mew=2.5, label="failed drone"),
            Line2D([], [], color="0.3", marker=">", label=f"move ({int(moved.sum())} drones)"),
        ],
        fontsize=8,
        loc="best",
    )
    ax.set_title(f"{_name(result)}: formation before and after the failure (top view)", fontsize=10)
    return fig


def deck_height(result: SimResult, info: RunInfo) -> np.ndarray:
    """Height of each drone above the deck surface ``(T, N)`` [m] (needs a deck)."""
    if info.deck is None:
        raise InvalidArgumentError("deck_height: the scenario has no deck")
    surface = info.deck.state(result.time)[:, DS_Z]
    return result.positions[..., 2] - surface[:, None]


def deck_altitude_figure(result: SimResult, info: RunInfo | None = None) -> Figure:
    """Height above the moving deck's surface over time, touchdowns marked (needs a deck)."""
    info = info or run_info(result)
    height = deck_height(result, info)
    t = result.time
    fig = new_figure(8.0, 4.2)
    ax = fig.add_subplot()
    _per_drone_lines(ax, result, t, height, (
        ("highest drone", "tab:red", lambda v: np.nanmax(v, axis=1)),
        ("median", "tab:blue", lambda v: np.nanmedian(v, axis=1)),
        ("lowest drone", "tab:green", lambda v: np.nanmin(v, axis=1)),
    ))  # fmt: skip
    ax.axhline(0.0, color="0.2", lw=1.0, label="deck surface")
    _finish_time_axis(
        fig, ax, result, info, "height above the deck [m]", "altitude above the moving deck"
    )
    return fig


def touchdown_speed_figure(result: SimResult, info: RunInfo | None = None) -> Figure:
    """Bar per drone of its touchdown speed relative to the surface [m/s]."""
    from formflight.viz.studies import touchdown_figure

    landed = np.asarray(result.status) == LANDED
    return touchdown_figure(
        result.drone_ids, result.touchdown_speed, f"{_name(result)}: touchdown speeds", landed
    )


# File stem -> figure, in the order the report shows them.
PLOTS: dict[str, Callable[[SimResult, RunInfo | None], Figure]] = {
    "trajectories": trajectories_figure,
    "position": position_figure,
    "tracking_error": tracking_error_figure,
    "separation": separation_figure,
    "rotor_thrusts": thrust_figure,
}


def plot_result(result: SimResult, out_dir: str | Path, prefix: str = "") -> list[Path]:
    """Write every plot of ``result`` as ``out_dir/{prefix}{name}.png``; returns the paths.

    Parameters
    ----------
    result : SimResult
    out_dir : path
        Created if missing.
    prefix : str
        Put before each file name (the report keeps several runs in one folder).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    info = run_info(result)
    plots = dict(PLOTS)
    if result.n_drones < 2:
        del plots["separation"]  # one drone has no separation
    if any(e.kind == "rotor_failure" for e in result.events):
        plots["reformation"] = reformation_figure
    if info.deck is not None:
        plots["deck_altitude"] = deck_altitude_figure
    if np.isfinite(result.touchdown_speed).any():
        plots["touchdown_speeds"] = touchdown_speed_figure
    return [
        save_png(make(result, info), out / f"{prefix}{name}.png") for name, make in plots.items()
    ]


def snapshot_indices(time: np.ndarray, count: int = SNAPSHOTS) -> np.ndarray:
    """Sample indices of ``count`` instants evenly spread from start to end."""
    return np.unique(np.round(np.linspace(0, len(time) - 1, count)).astype(int))


def _equal_xy(ax: Axes3D, pos: np.ndarray) -> None:
    """Same scale on x and y, so the formation's shape is not distorted.

    Not for a long transit (one extent over ``MAX_XY_ASPECT`` times the other):
    one scale would squash the swarm to a line.
    """
    p = pos[np.isfinite(pos).all(axis=-1)]
    if p.size == 0:
        return
    lo, hi = p.min(axis=0), p.max(axis=0)
    mid = (lo + hi) / 2
    half = np.maximum((hi - lo)[:2] / 2, 0.5) * 1.05
    if half.max() <= MAX_XY_ASPECT * half.min():
        half[:] = half.max()
    ax.set_xlim(mid[0] - half[0], mid[0] + half[0])
    ax.set_ylim(mid[1] - half[1], mid[1] + half[1])
    ax.set_zlim(min(0.0, lo[2]), hi[2] + 0.5)


def _name(result: SimResult) -> str:
    case = "" if result.case == "nominal" else f" [{result.case}]"
    return f"{result.scenario_name}{case} ({result.controller})"


def _finish_time_axis(
    fig: Figure, ax: Axes, result: SimResult, info: RunInfo, ylabel: str, title: str
) -> None:
    """Events marked, labels, grid, title, and one legend outside the axes."""
    handles, _ = ax.get_legend_handles_labels()
    handles += mark_events(ax, info, result.drone_ids)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.set_title(f"{_name(result)}: {title}", fontsize=11)
    fig.legend(handles=handles, loc="outside right upper", fontsize=8)


def _per_drone_lines(
    ax: Axes,
    result: SimResult,
    t: np.ndarray,
    values: np.ndarray,
    summaries: tuple[tuple[str, str, Callable[[np.ndarray], np.ndarray]], ...],
) -> None:
    """A line per drone for a small swarm, else the ``(label, colour, reduce)`` summaries."""
    if result.n_drones <= MAX_LINES:
        colours = drone_colours(result.n_drones)
        for i, name in enumerate(result.drone_ids):
            ax.plot(t, values[:, i], color=colours[i], lw=1.0, label=name)
        return
    for label, colour, reduce in summaries:
        ax.plot(t, reduce(values), color=colour, lw=1.0, label=label)
