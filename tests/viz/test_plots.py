"""`formflight plot`: the files it writes, and that what is drawn is the run's data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from matplotlib.lines import Line2D

from formflight.metrics.separation import separation_over_time
from formflight.planning.hierarchy import tree_from_ids
from formflight.planning.recovery import reform
from formflight.result import SimResult
from formflight.viz import plots
from formflight.viz.runinfo import RunInfo, featured_drones, run_info
from tests.cli.test_cli import ff  # its own process group, ended on every way out

PNG = b"\x89PNG\r\n\x1a\n"
EXPECTED = {
    "trajectories.png",
    "position.png",
    "tracking_error.png",
    "separation.png",
    "rotor_thrusts.png",
    "reformation.png",  # the run has a rotor failure
}


def test_plot_writes_every_png_for_a_saved_run(saved_result: Path, tmp_path: Path) -> None:
    res = ff("plot", str(saved_result), "--out", str(tmp_path / "pngs"))
    assert res.returncode == 0, res.stderr
    written = [Path(line) for line in res.stdout.splitlines()]
    assert {p.name for p in written} == EXPECTED
    for p in written:
        assert p.read_bytes()[:8] == PNG and p.stat().st_size > 10_000


@pytest.mark.parametrize("content", ["missing", "text", "other netCDF"])
def test_plot_of_a_missing_or_foreign_file_is_one_line_and_exit_2(
    tmp_path: Path, content: str
) -> None:
    path = tmp_path / "result.nc"
    if content == "text":
        path.write_text("not a netCDF file\n")
    elif content == "other netCDF":
        xr.Dataset({"t": ("time", np.arange(3.0))}).to_netcdf(path, engine="netcdf4")
    res = ff("plot", str(path))
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and str(path) in res.stderr
    assert "Traceback" not in res.stderr


def _lines(ax) -> list[Line2D]:  # type: ignore[no-untyped-def]
    """The data curves of an axes (not the axhline/axvline marks)."""
    return [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 2]


def _levels(ax) -> set[float]:  # type: ignore[no-untyped-def]
    """Heights of the horizontal marks (axhline) of an axes."""
    marks = [ln.get_ydata() for ln in ax.get_lines() if len(ln.get_ydata()) == 2]
    return {float(y[0]) for y in marks if y[0] == y[1]}


def _instants(ax) -> set[float]:  # type: ignore[no-untyped-def]
    """Times of the vertical marks (axvline) of an axes."""
    marks = [ln.get_xdata() for ln in ax.get_lines() if len(ln.get_xdata()) == 2]
    return {float(x[0]) for x in marks if x[0] == x[1]}


def test_separation_curve_is_the_metric_and_the_limits_are_the_scenarios(
    formation_result: SimResult,
) -> None:
    fig = plots.separation_figure(formation_result)
    ax = fig.axes[0]
    (curve,) = _lines(ax)
    np.testing.assert_array_equal(curve.get_xdata(), formation_result.time)
    np.testing.assert_array_equal(
        curve.get_ydata(), separation_over_time(formation_result.positions)
    )
    assert _levels(ax) == {0.8, 0.5}  # [formation] safe_distance, [metrics] collision_distance


def test_position_lines_are_positions_and_setpoints(formation_result: SimResult) -> None:
    fig = plots.position_figure(formation_result)
    n = formation_result.n_drones  # three drones: all are shown
    for axis, ax in enumerate(fig.axes[:3]):
        drawn = _lines(ax)
        assert len(drawn) == 2 * n
        for i in range(n):
            pos, sp = drawn[2 * i], drawn[2 * i + 1]
            np.testing.assert_array_equal(pos.get_ydata(), formation_result.states[:, i, 9 + axis])
            np.testing.assert_array_equal(sp.get_ydata(), formation_result.setpoints[:, i, axis])
            assert sp.get_linestyle() == "--"


def test_tracking_error_is_the_distance_to_the_setpoint(formation_result: SimResult) -> None:
    r = formation_result
    fig = plots.tracking_error_figure(r)
    for i, line in enumerate(_lines(fig.axes[0])):
        d = r.states[:, i, 9:12] - r.setpoints[:, i, :3]
        np.testing.assert_allclose(line.get_ydata(), np.sqrt((d**2).sum(axis=1)), rtol=1e-12)


def test_events_are_marked_on_every_time_axis(formation_result: SimResult) -> None:
    for make in (
        plots.position_figure,
        plots.tracking_error_figure,
        plots.separation_figure,
        plots.thrust_figure,
    ):
        for ax in make(formation_result).axes:
            if not ax.get_visible():
                continue
            assert 1.5 in _instants(ax), make.__name__  # the engine failure
            spans = [p.get_bbox() for p in ax.patches]  # axvspan: a rectangle in data x
            assert [(b.x0, b.x1) for b in spans] == [(0.5, 1.0)], make.__name__  # the gust


def test_thrust_limits_are_the_plants(formation_result: SimResult) -> None:
    fig = plots.thrust_figure(formation_result)
    for ax in (a for a in fig.axes if a.get_visible()):
        assert _levels(ax) == {0.0, formation_result.plant[0].max_rotor_thrust}
        assert len(_lines(ax)) == 4  # one line per rotor


def test_featured_drones_take_the_leader_and_one_per_level() -> None:
    tree = tree_from_ids(
        ["a", "b", "c", "d", "e", "f"],
        [None, "a", "a", "b", "b", "c"],
        [None, [1, 0, 0], [2, 0, 0], [1, 1, 0], [1, 2, 0], [2, 1, 0]],
        ["tight"] * 6,
    )
    info = RunInfo(tree.parent, tree.depth(), None, 0.6, (), ())
    assert featured_drones(info, 6, count=4) == [0, 1, 2, 3]  # a; b (level 1), c; d (level 2)
    assert featured_drones(info, 3, count=4) == [0, 1, 2]  # a small swarm: all


def test_tree_after_slot_moves_is_the_reformed_tree() -> None:
    # Oracle: planning.recovery.reform rewires the tree around a failed drone; the links
    # drawn after its moves (events name slots by their t = 0 holders) must be its tree.
    names = ["L", "S1", "S2", "F1", "F2", "F3"]
    tree = tree_from_ids(
        names,
        [None, "L", "L", "S1", "S1", "S2"],
        [None, [-1, 1, 0], [-1, -1, 0], [-1, 0.5, 0], [-1, -0.5, 0], [-1, 0, 0]],
        ["tight"] * 6,
    )
    new_tree, moves = reform(tree, 1)
    info = RunInfo(
        tree.parent,
        tree.depth(),
        0.8,
        0.6,
        (),
        (),
        slot_moves=tuple((2.0, m) for m in moves),
        failed_at=np.array([np.inf, 1.5, np.inf, np.inf, np.inf, np.inf]),
    )
    expected = {(int(new_tree.parent[d]), d) for d in np.flatnonzero(new_tree.parent >= 0)}
    assert {tuple(map(int, e)) for e in info.edges(3.0)} == expected
    before = {(int(tree.parent[d]), d) for d in range(1, 6)}
    assert {tuple(map(int, e)) for e in info.edges(1.0)} == before
    # Between the failure and the moves the failed drone has no links.
    assert all(1 not in e for e in info.edges(1.8))


def test_run_info_reads_the_scenario_inside_the_result(formation_result: SimResult) -> None:
    info = run_info(formation_result)
    assert info.parent is not None and info.parent.tolist() == [-1, 0, 1]
    assert info.safe_distance == 0.8 and info.collision_distance == 0.5
    assert [(w.start, w.end) for w in info.winds] == [(0.5, 1.0)]
    assert [e.kind for e in info.instants][:1] == ["rotor_failure"]


DECK = """
[deck]
position = [0.0, 0.0, 0.5]
velocity = [0.0, 0.0]
heave = { amplitude = 0.15, frequency = 0.3 }
"""
DECK_DRONES = """
[[drones.list]]
id = "a"
initial_position = [0.0, 0.0, 1.5]
waypoints = [{ time = 0.2, position = [0.0, 0.0, 0.0] }]

[[drones.list]]
id = "b"
initial_position = [1.5, 0.0, 1.5]
"""


def test_deck_runs_get_the_height_above_the_deck_and_touchdown_speeds(tmp_path: Path) -> None:
    from formflight.simulation import run
    from tests.conftest import make_scenario

    result = run(make_scenario(DECK_DRONES, duration=2.0, on_divergence="crash", extra=DECK))
    info = run_info(result)
    # The deck of the file, eq. of docs/landing.md: z(t) = z0 + A sin(2 pi f t), no phase.
    surface = 0.5 + 0.15 * np.sin(2 * np.pi * 0.3 * result.time)
    curves = _lines(plots.deck_altitude_figure(result, info).axes[0])
    for i, line in enumerate(curves):
        np.testing.assert_allclose(line.get_ydata(), result.states[:, i, 11] - surface, atol=1e-12)
    assert np.isfinite(result.touchdown_speed[0]) and np.isnan(result.touchdown_speed[1])
    bars = plots.touchdown_speed_figure(result, info).axes[0].patches
    heights = [float(b.get_height()) for b in bars]
    assert heights == [abs(float(result.touchdown_speed[0])), 0.0]  # b never touched: no bar
    names = {p.name for p in plots.plot_result(result, tmp_path)}
    assert {"deck_altitude.png", "touchdown_speeds.png"} <= names
