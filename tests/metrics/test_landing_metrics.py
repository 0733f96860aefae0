"""Landing metrics on hand-built results whose contact records are known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formflight.dynamics.params import QuadParams
from formflight.metrics.landing import landing_errors, landing_metrics
from formflight.result import CRASHED, LANDED, SimResult


def _result(
    normal: list[float],
    horizontal: list[float],
    time: list[float],
    where: list[list[float]],
    on_deck: list[bool],
    status: list[int],
) -> SimResult:
    n = len(normal)
    log = np.zeros((2, n, 12))
    return SimResult(
        time=np.array([0.0, 1.0]),
        states=log,
        setpoints=np.zeros((2, n, 4)),
        inputs=np.zeros((2, n, 4)),
        rotor_thrusts=np.zeros((2, n, 4)),
        drone_ids=tuple(f"d{i}" for i in range(n)),
        plant=(QuadParams(),) * n,
        status=np.array(status, dtype=np.int64),
        touchdown_time=np.array(time),
        touchdown_speed=np.array(normal),
        events=(),
        scenario_name="hand-built",
        scenario_text="",
        controller="lqr",
        seed=0,
        settling_band=0.02,
        version="test",
        touchdown_horizontal_speed=np.array(horizontal),
        touchdown_position=np.array(where, dtype=float),
        on_deck=np.array(on_deck),
    )


# Three drones: normal and horizontal parts picked as Pythagorean pairs so the
# magnitudes are exact: (0.3, 0.4) -> 0.5, (0.05, 0.12) -> 0.13, (0.08, 0.06) -> 0.1.
NORMAL = [0.3, 0.05, 0.08]
HORIZONTAL = [0.4, 0.12, 0.06]
TIMES = [12.5, 14.0, 13.25]
PADS = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, -1.0]])
# Contact points 0.03 m, 0.05 m (a 3-4-5 offset) and 0 m from their pads.
WHERE = [[0.03, 0.0], [1.03, 0.04], [0.0, -1.0]]


def test_touchdown_speed_is_the_magnitude_of_both_parts() -> None:
    res = _result(NORMAL, HORIZONTAL, TIMES, WHERE, [True] * 3, [LANDED, CRASHED, LANDED])
    m = landing_metrics(res, PADS)
    assert m.max_touchdown_speed_mps == pytest.approx(0.5)
    # (0.5 + 0.13 + 0.1) / 3; the normal parts alone would give 0.1433.
    assert m.mean_touchdown_speed_mps == pytest.approx((0.5 + 0.13 + 0.1) / 3)
    assert m.max_touchdown_normal_speed_mps == pytest.approx(0.3)
    assert m.max_touchdown_horizontal_speed_mps == pytest.approx(0.4)
    # The last drone down touched at 14.0 s, not the first (12.5) or the last listed.
    assert m.landing_time_s == 14.0
    # Only drones that are on the deck and LANDED count: the second crashed.
    assert m.landed == 2
    assert m.max_landing_error_m == pytest.approx(0.05)
    assert m.mean_landing_error_m == pytest.approx((0.03 + 0.05 + 0.0) / 3)


def test_the_mean_speed_weighs_the_horizontal_part_even_when_it_dominates() -> None:
    # Pure sideways contacts: the normal parts are zero, the speed is all horizontal.
    res = _result([0.0, 0.0], [0.2, 0.6], [1.0, 2.0], [[0, 0], [1, 0]], [True] * 2, [LANDED] * 2)
    m = landing_metrics(res, PADS[:2])
    assert m.mean_touchdown_speed_mps == pytest.approx(0.4)
    assert m.max_touchdown_speed_mps == pytest.approx(0.6)
    assert m.max_touchdown_normal_speed_mps == 0.0


def test_a_drone_off_the_deck_has_no_landing_error_and_does_not_count_as_landed() -> None:
    on = [True, False, True]
    res = _result(NORMAL, HORIZONTAL, TIMES, WHERE, on, [LANDED] * 3)
    err = landing_errors(res, PADS)
    np.testing.assert_allclose(err[[0, 2]], [0.03, 0.0], atol=1e-15)
    assert math.isnan(err[1])
    m = landing_metrics(res, PADS)
    assert m.landed == 2
    assert math.isnan(m.max_landing_error_m) and math.isnan(m.mean_landing_error_m)
    assert m.to_dict()["max_landing_error_m"] is None
