"""The links study's figures show the judged runs' verdicts, cell by cell."""

from __future__ import annotations

import math

import numpy as np

from formflight.studies import links as ls
from formflight.viz.links import grid_figure, heartbeat_figure, range_figure


def _judged(point: ls.LinkPoint, subject: str = "a/lqr", **failed: bool) -> ls.Judged:
    outcome = ls.Outcome(
        subject, point, 0, None, True, 1, 1, 10.0, 1.0, 0, 0, 0, math.nan, 0, math.nan, 1.0,
        np.zeros((1, 3)),
    )  # fmt: skip
    return ls.Judged(outcome, {"collision": False, "settling": False} | failed, 1.0, 0.0)


def _texts(ax) -> dict[tuple[float, float], str]:  # type: ignore[no-untyped-def]
    return {t.get_position(): t.get_text() for t in ax.texts}


def test_the_grid_puts_each_runs_letters_in_its_delay_and_loss_cell() -> None:
    judged = [
        _judged(ls.LinkPoint(0.0, 0.0)),
        _judged(ls.LinkPoint(0.3, 0.0), settling=True),
        _judged(ls.LinkPoint(0.0, 0.5), collision=True, settling=True),
        _judged(ls.LinkPoint(0.3, 0.5)),
        _judged(ls.LinkPoint(0.0, 0.5, bursty=True), collision=True),
        _judged(ls.LinkPoint(0.3, 0.5, bursty=True), settling=True),
    ]
    independent, bursty = grid_figure(judged, ["a/lqr"]).axes[:2]
    # Cells at (delay index, loss index); zero loss shows in both panels.
    assert _texts(independent) == {(0, 0): "ok", (1, 0): "S", (0, 1): "CS", (1, 1): "ok"}
    assert _texts(bursty) == {(0, 0): "ok", (1, 0): "S", (0, 1): "C", (1, 1): "S"}


def test_the_range_row_runs_from_no_limit_to_the_shortest_range() -> None:
    judged = [
        _judged(ls.LinkPoint(), "a/lqr"),
        _judged(ls.LinkPoint(range=4.0), "a/lqr"),
        _judged(ls.LinkPoint(range=1.0), "a/lqr", collision=True),
        _judged(ls.LinkPoint(), "b/smc"),
        _judged(ls.LinkPoint(range=1.0), "b/smc", settling=True),
    ]
    ax = range_figure(judged, ["a/lqr", "b/smc"]).axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["none", "4", "1"]
    assert _texts(ax) == {(0, 0): "ok", (1, 0): "ok", (2, 0): "C", (0, 1): "ok", (2, 1): "S"}


def test_the_heartbeat_figure_plots_the_rates_and_every_delay() -> None:
    common = dict(drone_hours=1.0, collisions=0, delivery_ratio=0.7, runs=2)
    rows = [
        ls.HeartbeatRow(False, 0.3, True, t, false_alarms=k, runs_with_false_alarm=k,
                        per_drone_hour=float(k), per_drone_hour_upper95=float(k) + 3.0,
                        detected=0, missed=0, delay_min_s=math.nan, delay_median_s=math.nan,
                        delay_max_s=math.nan, delays_s=(), **common)  # type: ignore[arg-type]
        for t, k in ((0.25, 4), (0.5, 1))
    ] + [
        ls.HeartbeatRow(True, 0.3, True, 0.5, false_alarms=0, runs_with_false_alarm=0,
                        per_drone_hour=0.0, per_drone_hour_upper95=3.0, detected=2, missed=0,
                        delay_min_s=0.5, delay_median_s=0.55, delay_max_s=0.6,
                        delays_s=(0.5, 0.6), **common)  # type: ignore[arg-type]
    ]  # fmt: skip
    rates, delays = heartbeat_figure(rows).axes
    (bars,) = rates.containers  # one error-bar series: the line through the rates
    np.testing.assert_allclose(bars.lines[0].get_ydata(), [4.0, 1.0])
    np.testing.assert_allclose(bars.lines[0].get_xdata(), [0.25, 0.5])
    dots = np.concatenate(
        [c.get_offsets()[:, 1] for c in delays.collections if len(c.get_offsets())]
    )
    np.testing.assert_allclose(sorted(dots), [0.5, 0.6])
