"""Winds drawn from the seed: the draw's ranges and distribution, and the run flies it.

Expectations: the definitions (a factor uniform in ``strength_scale``, a turn uniform in
[-spread, spread] about z, a shift uniform in [-jitter, jitter]) checked draw by draw
and, over many seeds, against the uniform law's mean and spread; and a run with the
drawn wind written out as a fixed wind, which must fly the same bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from formflight.errors import ScenarioError
from formflight.io.scenario import parse_scenario
from formflight.simulation.run import drawn_winds, run
from tests.conftest import drone, make_scenario

WIND = {"type": "wind", "start": 1.0, "end": 2.5, "force": [0.6, 0.3, -0.2]}
RANDOM = {"strength_scale": [0.5, 1.5], "heading_spread": 0.5, "start_jitter": 0.4}


def scenario(seed: int = 0, **wind: object):
    events = {"events": [WIND | wind, WIND | {"start": 0.2, "end": 0.6}]}
    return make_scenario([drone("a", (0.0, 0.0, 5.0))], duration=3.0, seed=seed, extra=events)


def test_fixed_winds_fly_as_written_and_draw_nothing() -> None:
    for (start, end, force), w in zip(drawn_winds(scenario()), scenario().winds, strict=True):
        assert (start, end) == (w.start, w.end)
        np.testing.assert_array_equal(force, w.force)


def test_each_draw_is_in_its_range_and_keeps_the_vertical_force() -> None:
    f = np.array(WIND["force"])
    horizontal = math.hypot(f[0], f[1])
    for seed in range(200):
        (start, end, force), fixed = drawn_winds(scenario(seed, **RANDOM))
        scale = force[2] / f[2]  # the vertical part is only scaled
        assert 0.5 - 1e-12 <= scale <= 1.5 + 1e-12
        assert math.hypot(force[0], force[1]) == pytest.approx(scale * horizontal, rel=1e-12)
        turn = math.atan2(force[1], force[0]) - math.atan2(f[1], f[0])
        assert abs(turn) <= 0.5 + 1e-12
        assert end - start == pytest.approx(1.5, abs=1e-12) and abs(start - 1.0) <= 0.4 + 1e-12
        assert fixed[0] == 0.2 and fixed[1] == 0.6  # the second wind is not random


def test_over_many_seeds_the_draws_are_uniform_and_the_same_seed_draws_the_same() -> None:
    n = 2000
    f = np.array(WIND["force"])
    scale, turn, shift = np.empty(n), np.empty(n), np.empty(n)
    for seed in range(n):
        start, _, force = drawn_winds(scenario(seed, **RANDOM))[0]
        scale[seed] = force[2] / f[2]
        turn[seed] = math.atan2(force[1], force[0]) - math.atan2(f[1], f[0])
        shift[seed] = start - 1.0
    # A uniform on [a, b] has mean (a + b) / 2 and sd (b - a) / sqrt(12): four standard
    # errors of the mean, and the sd within 10 %.
    for values, (a, b) in ((scale, (0.5, 1.5)), (turn, (-0.5, 0.5)), (shift, (-0.4, 0.4))):
        sd = (b - a) / math.sqrt(12)
        assert abs(values.mean() - (a + b) / 2) < 4 * sd / math.sqrt(n)
        assert values.std() == pytest.approx(sd, rel=0.1)
    a, b = drawn_winds(scenario(7, **RANDOM)), drawn_winds(scenario(7, **RANDOM))
    np.testing.assert_array_equal(a[0][2], b[0][2])


def test_no_wind_starts_before_the_run() -> None:
    early = {"start": 0.1, "end": 0.5, "start_jitter": 1.0}
    starts = [drawn_winds(scenario(s, **early))[0][0] for s in range(100)]
    assert min(starts) == 0.0 and max(starts) <= 1.1


def test_the_run_flies_the_drawn_wind_exactly() -> None:
    drawn = scenario(3, **RANDOM)
    (start, end, force), _ = drawn_winds(drawn)
    fixed = scenario(3, start=start, end=end, force=force.tolist())
    np.testing.assert_array_equal(run(drawn).states, run(fixed).states)


def test_a_random_wind_survives_the_file_and_bad_ranges_are_refused() -> None:
    sc = scenario(0, **RANDOM)
    assert parse_scenario(sc.to_toml()).winds == sc.winds
    for bad, words in (({"strength_scale": [2.0, 1.0]}, "strength_scale"),
                       ({"heading_spread": 4.0}, "heading_spread")):  # fmt: skip
        with pytest.raises(ScenarioError, match=words):
            scenario(0, **bad)
