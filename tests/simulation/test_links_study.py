"""The links study (studies.links): its links, its judging, its breaking points, its command."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.stats import poisson

import formflight
from formflight.errors import FormflightError
from formflight.simulation.messages import link_settings
from formflight.studies import links as ls
from tests.processes import formflight as ff


def _outcome(**changes: Any) -> ls.Outcome:
    """A made-up run of 3 drones that does everything right, with ``changes``."""
    fields: dict[str, Any] = {
        "subject": "s/lqr",
        "point": ls.LinkPoint(),
        "seed": 0,
        "heartbeat_timeout": None,
        "fault": True,
        "n_drones": 3,
        "healthy": 3,
        "duration_s": 36.0,
        "settling_time_s": 4.0,
        "collisions": 0,
        "crashed": 0,
        "landed": 3,
        "max_touchdown_speed_mps": 0.1,
        "false_alarms": 0,
        "detection_delay_s": math.nan,
        "delivery_ratio": 1.0,
        "final_positions": np.zeros((3, 3)),
        "lands": False,
        "detects": False,
        "has_fault": False,
    }
    return ls.Outcome(**(fields | changes))


# ---------------------------------------------------------------- links


@pytest.mark.parametrize(("mean", "length"), [(0.1, 5.0), (0.3, 5.0), (0.5, 2.0)])
def test_the_gilbert_chain_loses_the_mean_in_bursts_of_the_length(
    mean: float, length: float
) -> None:
    b = ls.gilbert_elliott(mean, length)
    # The chain's stationary distribution from its transition matrix (left eigenvector
    # of eigenvalue 1), not from the formula the function inverts.
    chain = np.array([[1 - b.p_bad, b.p_bad], [b.p_good, 1 - b.p_good]])
    w, v = np.linalg.eig(chain.T)
    pi = np.real(v[:, np.argmin(abs(w - 1))])
    pi /= pi.sum()
    assert pi @ [b.loss_good, b.loss_bad] == pytest.approx(mean, rel=1e-12)
    # A bad state's stay is geometric: mean 1 / p_good packets, every one lost.
    assert 1.0 / b.p_good == pytest.approx(length) and b.loss_bad == 1.0
    with pytest.raises(FormflightError, match="mean_loss"):
        ls.gilbert_elliott(1.0)


def test_the_grid_flies_every_point_it_lists_with_the_links_it_says() -> None:
    grid = ls.Grid(delays=(0.0, 0.2), losses=(0.0, 0.3), ranges=(2.5,))
    points = grid.points()
    # 2 delays x 2 independent losses, 2 delays x 1 bursty loss (zero loss is one point), 1 range.
    assert len(points) == 2 * 2 + 2 * 1 + 1 == len(set(points))
    base = formflight.load_scenario("hierarchical-formation")
    n = base.n_drones
    sender, receiver = np.arange(n), (np.arange(n) + 1) % n
    for p in points:
        sc = ls.with_links(base, p, heartbeat_timeout=0.25)
        assert sc.communication is not None and sc.communication.heartbeat_timeout == 0.25
        # What the message layer reads from the table, for every link.
        got = link_settings(sc).resolve(sender, receiver)
        np.testing.assert_array_equal(got.delay, p.delay)
        np.testing.assert_array_equal(got.range, math.inf if p.range is None else p.range)
        np.testing.assert_array_equal(got.range_soft, got.range)  # a hard edge
        if p.bursty:
            np.testing.assert_array_equal(got.loss, 0.0)
            mean = got.p_bad / (got.p_bad + got.p_good)  # the Gilbert model's stationary loss
            np.testing.assert_allclose(mean, p.loss, rtol=1e-12)
            np.testing.assert_allclose(1.0 / got.p_good, ls.BURST_LENGTH)
        else:
            np.testing.assert_array_equal(got.loss, p.loss)
            np.testing.assert_array_equal(got.p_bad, 0.0)
    assert ls.with_links(base, None).communication is None


def test_a_point_keeps_the_scenarios_contact_rules_and_replaces_its_links() -> None:
    base = formflight.load_scenario("radio-failure")  # 20 ms + 20 ms jitter, 5 % loss
    assert base.communication is not None
    sc = ls.with_links(base, ls.LinkPoint(delay=0.1, loss=0.2, bursty=True))
    comm = sc.communication
    assert comm is not None
    assert (comm.delay, comm.jitter, comm.loss) == (0.1, 0.0, 0.0)
    assert comm.burst is not None and comm.burst.p_good == 1.0 / ls.BURST_LENGTH
    for key in ("land_after", "hold_after", "extrapolate_for", "heartbeat_timeout"):
        assert getattr(comm, key) == getattr(base.communication, key)
    assert sc.radio_failures == base.radio_failures


# ---------------------------------------------------------------- judging


def test_judging_applies_each_criterion_where_the_subject_has_it() -> None:
    plain = ls.judge(_outcome(), _outcome())
    assert plain.failed == {"collision": False, "settling": False}
    lands = _outcome(lands=True, settling_time_s=math.nan)
    assert set(ls.judge(lands, lands).failed) == {"collision", "touchdown"}
    fault = _outcome(detects=True, has_fault=True, detection_delay_s=0.3)
    assert set(ls.judge(fault, fault).failed) == set(ls.CRITERIA) - {"touchdown"}


@pytest.mark.parametrize(
    ("changes", "fails"),
    [
        ({"settling_time_s": 5.0}, False),  # 25 % later: on the margin, held
        ({"settling_time_s": 5.01}, True),
        ({"settling_time_s": 2.0}, False),  # faster is no loss
        ({"settling_time_s": math.nan}, True),  # never settles
        ({"final_positions": np.array([[0.0, 0.0, 0.25], [0, 0, 0], [0, 0, 0]])}, False),
        ({"final_positions": np.array([[0.0, 0.0, 0.26], [0, 0, 0], [0, 0, 0]])}, True),
        # A drone with a fault (NaN) does not count; the others still must end in place.
        ({"final_positions": np.array([[np.nan] * 3, [0, 0, 0], [0, 0, 0]])}, False),
    ],
)
def test_settling_is_lost_when_late_never_or_ending_elsewhere(
    changes: dict[str, Any], fails: bool
) -> None:
    assert ls.judge(_outcome(**changes), _outcome()).failed["settling"] is fails


@pytest.mark.parametrize(
    ("changes", "fails"),
    [
        ({}, False),
        ({"max_touchdown_speed_mps": 0.3}, False),  # the limit itself is soft
        ({"max_touchdown_speed_mps": 0.31}, True),
        ({"max_touchdown_speed_mps": math.nan, "landed": 0}, True),  # never touched down
        ({"landed": 2}, True),  # one came down off the deck, or crashed
    ],
)
def test_a_touchdown_fails_above_the_limit_or_off_the_deck(
    changes: dict[str, Any], fails: bool
) -> None:
    base = _outcome(lands=True)
    assert ls.judge(_outcome(lands=True, **changes), base).failed["touchdown"] is fails


def test_collisions_false_alarms_and_missed_faults_fail_at_the_first() -> None:
    base = _outcome(detects=True, has_fault=True, detection_delay_s=0.3)
    cases = [
        ({"collisions": 1}, "collision"),
        ({"false_alarms": 1}, "false_alarm"),
        ({"detection_delay_s": -3.0}, "false_alarm"),  # declared while it was still healthy
        ({"detection_delay_s": math.nan}, "missed"),
    ]
    for changes, criterion in cases:
        judged = ls.judge(_outcome(**(base.__dict__ | changes)), base)
        assert [c for c, bad in judged.failed.items() if bad] == [criterion]
        assert judged.letters == ls.LETTER[criterion]


def _line(axis: str, values: list[float], fails: list[bool]) -> list[ls.Judged]:
    out = []
    for v, bad in zip(values, fails, strict=True):
        point = {
            "delay": ls.LinkPoint(delay=v),
            "loss": ls.LinkPoint(loss=v),
            "bursty loss": ls.LinkPoint(loss=v, bursty=v > 0),
            "range": ls.LinkPoint(range=None if math.isinf(v) else v),
        }[axis]
        out.append(ls.Judged(_outcome(point=point), {"collision": bad}, 1.0, 0.0))
    return out


def test_the_breaking_point_is_the_first_failing_value_from_the_benign_end() -> None:
    delays = _line("delay", [0.5, 0.0, 0.1, 0.2, 0.3], [True, False, False, True, False])
    ranges = _line("range", [1.0, 2.0, 4.0], [True, True, False])
    got = {b.axis: b for b in ls.breaking_points(delays + ranges)}
    d = got["delay"]
    assert (d.value, d.holds, d.recovers, d.tested) == (0.2, False, True, (0, 0.1, 0.2, 0.3, 0.5))
    # The origin (zero delay, loss and range limit) lies on every line: the range line's
    # benign end, no limit; the loss lines hold the origin alone, so they are no axis.
    r = got["range"]
    assert (r.value, r.holds, r.recovers) == (2.0, False, False)
    assert r.tested == (math.inf, 4.0, 2.0, 1.0)
    assert set(got) == {"delay", "range"}


def test_the_frontier_is_the_least_failing_delay_at_each_loss() -> None:
    judged = [
        ls.Judged(_outcome(point=ls.LinkPoint(delay=d, loss=x)), {"collision": bad}, 1.0, 0.0)
        for d, x, bad in [(0.0, 0.0, False), (0.3, 0.0, True), (0.0, 0.5, True), (0.3, 0.5, True)]
    ]
    assert ls.frontier(judged, "s/lqr", bursty=False) == {0.0: 0.3, 0.5: 0.0}
    assert ls.frontier(judged, "s/lqr", bursty=True) == {0.0: 0.3}  # zero loss is in both


# ---------------------------------------------------------------- heartbeats


def test_the_poisson_upper_bound_is_the_mean_that_makes_so_few_alarms_5_percent_likely() -> None:
    assert ls.poisson_upper95(0) == pytest.approx(math.log(20.0))  # exp(-mu) = 0.05
    for k in (1, 2, 7):
        assert poisson.cdf(k, ls.poisson_upper95(k)) == pytest.approx(0.05)


def test_heartbeat_rows_count_alarms_per_drone_hour_and_the_detection_delays() -> None:
    point = ls.LinkPoint(delay=0.02, loss=0.3, bursty=True, jitter=0.02)
    quiet = [
        _outcome(point=point, heartbeat_timeout=0.5, fault=False, false_alarms=k, healthy=10)
        for k in (0, 2, 1)
    ]
    loud = [
        _outcome(point=point, heartbeat_timeout=0.5, healthy=9, detection_delay_s=t)
        for t in (0.5, 0.6, math.nan)
    ]
    none, fault = ls.heartbeat_summary(quiet + loud)
    hours = 3 * 10 * 36.0 / 3600  # 3 runs of 10 healthy drones for 36 s: 0.3 drone-hours
    assert (none.fault, none.runs, none.false_alarms, none.runs_with_false_alarm) == (
        False,
        3,
        3,
        2,
    )
    assert none.drone_hours == pytest.approx(hours)
    assert none.per_drone_hour == pytest.approx(3 / hours)
    assert none.per_drone_hour_upper95 == pytest.approx(ls.poisson_upper95(3) / hours)
    assert (none.detected, none.missed) == (0, 0)
    assert (fault.detected, fault.missed, fault.delays_s) == (2, 1, (0.5, 0.6))
    assert (fault.delay_min_s, fault.delay_median_s, fault.delay_max_s) == (0.5, 0.55, 0.6)


def test_the_heartbeat_plan_flies_radio_failure_with_its_delay_and_without_its_fault() -> None:
    plan = ls.HeartbeatPlan(seeds=(0, 1), losses=(0.1,), timeouts=(0.25, 1.0), kinds=(True,))
    jobs = ls.heartbeat_jobs(plan)
    assert len(jobs) == 2 * 2 * 2  # fault or not x timeouts x seeds
    quiet = next(j for j in jobs if not j.fault).scenario()
    loud = next(j for j in jobs if j.fault).scenario()
    assert quiet.radio_failures == () and len(loud.radio_failures) == 1
    comm = quiet.communication
    assert comm is not None and (comm.delay, comm.jitter) == (0.02, 0.02)
    assert {j.heartbeat_timeout for j in jobs} == {0.25, 1.0}


# ---------------------------------------------------------------- the command


def test_the_command_sweeps_a_lone_drone_that_no_link_can_break(tmp_path: Path) -> None:
    # A single drone listens to nobody: with any links it flies exactly as with none,
    # so every criterion holds and the settling ratio is exactly 1.
    out = tmp_path / "links"
    res = ff(
        "links-sweep", "--subjects", "step-response", "--delays", "0,0.2", "--losses", "0",
        "--ranges", "", "--no-bursty", "--heartbeat-seeds", "0", "--processes", "2",
        "--json", "--out", str(out),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    payload = json.loads(res.stdout)
    rows = payload["results"]
    assert [r["point"]["delay"] for r in rows] == [0.0, 0.2]
    for r in rows:
        assert r["failed"] == {"collision": False, "settling": False}
        assert r["settling_ratio"] == 1.0 and r["drift_m"] == 0.0
    assert {b["axis"] for b in payload["breaking_points"]} == {"delay"}
    assert all(b["holds"] for b in payload["breaking_points"])
    assert payload["heartbeat"]["summary"] == []
    assert json.loads((out / "links.json").read_text()) == payload
    assert (out / "links_grid.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_command_refuses_a_bad_subject_in_one_line() -> None:
    res = ff("links-sweep", "--subjects", "nowhere")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    (line,) = res.stderr.strip().splitlines()
    assert "nowhere" in line


@pytest.mark.parametrize(
    ("option", "value"),
    [("subjects", "step-response:pd"), ("losses", "0,1"), ("delays", "-0.1"), ("ranges", "0")],
)
def test_the_command_names_the_option_it_refuses(option: str, value: str) -> None:
    from rich.console import Console

    from formflight.cli.links import links_sweep

    kwargs: dict[str, Any] = {"subjects": "step-response", "delays": "0", "losses": "0"}
    kwargs |= {"ranges": "", "bursty": False, "heartbeat_seeds": 0, "timeouts": None}
    kwargs |= {"out_dir": None, "processes": 1, "as_json": True, option: value}
    quiet = Console(quiet=True)
    with pytest.raises(FormflightError, match=f"^--{option}: "):
        links_sweep(quiet, quiet, True, **kwargs)
