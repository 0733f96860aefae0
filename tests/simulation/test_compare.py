"""`settling_ratios`: the SMC-PD over LQR-I swarm settling time of each case.

The run records are built by hand with settling times chosen so that the ratio
and its inverse differ, so the expected numbers are plain divisions written
out below, not the code's output.
"""

from __future__ import annotations

import pytest

from formflight.studies.compare import Run, settling_ratios


def _run(case: str, controller: str, settling: float | None) -> Run:
    """A run record holding only the swarm settling time [s] (all the ratio reads)."""
    return Run(case, controller, {"swarm": {"settling_time_s": settling}})


def test_the_ratio_is_smc_settling_over_lqr_settling_per_case() -> None:
    runs = [
        _run("nominal", "lqr", 10.0),
        _run("nominal", "smc", 5.6),
        _run("disturbance", "lqr", 8.0),
        _run("disturbance", "smc", 12.0),
    ]
    ratios = settling_ratios(runs)
    # SMC over LQR: 5.6 s / 10 s (SMC faster, the thesis's direction) and 12 s / 8 s (slower).
    assert ratios == {"nominal": pytest.approx(0.56), "disturbance": pytest.approx(1.5)}
    assert list(ratios) == ["nominal", "disturbance"]  # the cases in the order they ran


def test_the_order_of_the_runs_does_not_matter() -> None:
    # SMC listed before LQR, and the cases interleaved: the pairing is by name.
    runs = [
        _run("b", "smc", 3.0),
        _run("a", "smc", 2.0),
        _run("a", "lqr", 8.0),
        _run("b", "lqr", 4.0),
    ]
    assert settling_ratios(runs) == {"b": pytest.approx(3.0 / 4.0), "a": pytest.approx(2.0 / 8.0)}


def test_other_numerator_and_denominator() -> None:
    runs = [_run("nominal", "lqr", 6.0), _run("nominal", "smc", 4.0)]
    assert settling_ratios(runs, numerator="lqr", denominator="smc") == {
        "nominal": pytest.approx(6.0 / 4.0)
    }


@pytest.mark.parametrize(
    ("lqr", "smc"),
    [
        (None, 4.0),  # LQR never settled in its band: no ratio
        (5.0, None),  # SMC never settled
        (0.0, 4.0),  # LQR settled at once: dividing by zero says nothing
    ],
)
def test_no_ratio_where_a_settling_time_is_missing_or_zero(
    lqr: float | None, smc: float | None
) -> None:
    runs = [_run("nominal", "lqr", lqr), _run("nominal", "smc", smc)]
    assert settling_ratios(runs) == {"nominal": None}


def test_a_case_flown_by_one_controller_only_has_no_ratio() -> None:
    runs = [_run("nominal", "lqr", 5.0), _run("nominal", "smc", 2.5), _run("windy", "lqr", 7.0)]
    assert settling_ratios(runs) == {"nominal": pytest.approx(0.5), "windy": None}
