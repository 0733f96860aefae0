"""The sweep summary against sums written out, and its interval against the sampling law."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from formflight.errors import InvalidArgumentError
from formflight.studies.sweep_summary import ratio_interval, summarize_sweep


def row(case: str, ctrl: str, seed: int, settle: float, **extra: object) -> dict:
    base = {"case": case, "controller": ctrl, "seed": seed, "params": json.dumps({}),
            "error": None, "settling_time_s": settle, "collisions": 0, "crashed": 0,
            "rotor_energy_j": 100.0, "energy_efficiency_m_per_kj": 5.0}  # fmt: skip
    return base | extra


def test_the_ratio_is_of_the_paired_means_and_the_shares_are_counts() -> None:
    rows = [row("nominal", "lqr", s, 10.0 + s) for s in range(4)]
    rows += [row("nominal", "smc", s, 5.0 + s) for s in range(3)]
    rows.append(row("nominal", "smc", 3, math.nan, collisions=2))  # did not settle
    rows.append(row("nominal", "smc", 4, math.nan, error="DivergenceError: x"))
    (case,) = summarize_sweep(rows)
    # Pairs: seeds 0-2 (seed 3's SMC run did not settle).
    assert case.pairs == 3
    assert case.ratio == pytest.approx((5 + 6 + 7) / (10 + 11 + 12), rel=1e-15)
    smc = case.shares["smc"]
    assert (smc.runs, smc.failed) == (4, 1)
    assert (smc.settled, smc.collided, smc.crashed) == (0.75, 0.25, 0.0)
    assert smc.mean_settling_time_s == pytest.approx(6.0)
    assert case.shares["lqr"].settled == 1.0


def test_the_interval_covers_the_true_ratio_about_95_percent_of_the_time() -> None:
    # Paired samples with a known ratio of means (0.56): over 60 independent studies of
    # 100 seeds the BCa interval should cover it in about 95 % of them; a binomial
    # band of four standard deviations around 0.95 (0.83 to 1) is the test.
    rng = np.random.default_rng(5)
    covered = 0
    studies = 60
    for k in range(studies):
        base = rng.normal(10.0, 1.0, 100)
        lqr = base + rng.normal(0.0, 0.5, 100)
        smc = 0.56 * base + rng.normal(0.0, 0.5, 100)
        ratio, low, high = ratio_interval(smc, lqr, seed=k)
        assert low <= ratio <= high
        covered += low <= 0.56 <= high
    p, sd = 0.95, math.sqrt(0.95 * 0.05 / studies)
    assert covered / studies >= p - 4 * sd


def test_a_deterministic_case_has_a_zero_width_interval_and_a_missing_controller_is_named() -> None:
    rows = [row("nominal", c, s, t) for s in range(5) for c, t in (("lqr", 4.0), ("smc", 5.0))]
    (case,) = summarize_sweep(rows)
    assert (case.ratio, case.ratio_low, case.ratio_high) == (1.25, 1.25, 1.25)
    with pytest.raises(InvalidArgumentError, match="'pid'"):
        summarize_sweep(rows, numerator="pid")
