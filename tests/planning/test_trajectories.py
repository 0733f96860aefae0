"""Straight-line transitions: profiles against their closed forms, timing, separation, planner."""

from __future__ import annotations

import numpy as np
import pytest

from formflight.errors import FormflightError
from formflight.planning.assignment import assign
from formflight.planning.base import Inbox
from formflight.planning.trajectories import (
    TrajectoryPlanner,
    plan_transition,
    time_scaling,
    transition_separation,
)


def _crossing(seed: int, n: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Random starts and goals in a 4 m box: random pairings make paths cross and pass close."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-2, 2, (n, 3)), rng.uniform(-2, 2, (n, 3))


def _dense_min(tr, samples: int = 40001) -> tuple[float, float]:
    """Least pairwise distance over a dense time grid, and the grid's step [s]."""
    t = np.linspace(tr.start_time, tr.end_time, samples)
    p = tr.position(t)
    i, j = np.triu_indices(p.shape[1], k=1)
    return float(np.linalg.norm(p[:, i] - p[:, j], axis=-1).min()), float(t[1] - t[0])


def test_min_jerk_scaling_closed_form() -> None:
    tau = np.linspace(0, 1, 101)
    s, ds = time_scaling(tau, "min_jerk")
    assert s[0] == 0 and s[-1] == pytest.approx(1.0)
    assert ds[0] == 0 and ds[-1] == pytest.approx(0.0)
    assert ds.max() == pytest.approx(15 / 8)  # at tau = 1/2
    # ds is the derivative of s (central differences).
    assert np.gradient(s, tau)[1:-1] == pytest.approx(ds[1:-1], abs=2e-3)


@pytest.mark.parametrize("profile", ["linear", "min_jerk"])
@pytest.mark.parametrize("synchronized", [True, False])
def test_endpoints_and_holding(profile: str, synchronized: bool) -> None:
    a, b = _crossing(1)
    tr = plan_transition(a, b, 1.2, profile, synchronized, start_time=0.5)  # type: ignore[arg-type]
    assert tr.position(0.0) == pytest.approx(a)
    assert tr.position(0.5) == pytest.approx(a)
    assert tr.position(tr.end_time) == pytest.approx(b)
    assert tr.position(tr.end_time + 3.0) == pytest.approx(b)
    assert tr.velocity(tr.end_time + 3.0) == pytest.approx(np.zeros_like(a))


@pytest.mark.parametrize("profile", ["linear", "min_jerk"])
def test_synchronized_arrival_at_the_time_the_longest_move_needs(profile: str) -> None:
    a, b = _crossing(2)
    vmax = np.array([1.0, 0.5, 2.0, 1.5, 0.8])
    tr = plan_transition(a, b, vmax, profile, True)  # type: ignore[arg-type]
    d = np.linalg.norm(b - a, axis=1)
    factor = 15 / 8 if profile == "min_jerk" else 1.0
    assert tr.durations == pytest.approx(np.full(5, np.max(factor * d / vmax)))
    # Nobody is there a moment before the end; everyone is at the end.
    before = np.linalg.norm(tr.position(tr.end_time - 1e-3) - b, axis=1)
    assert np.all(before > 0)
    assert tr.synchronized


@pytest.mark.parametrize("profile", ["linear", "min_jerk"])
@pytest.mark.parametrize("synchronized", [True, False])
def test_peak_speed_against_closed_form_and_limits(profile: str, synchronized: bool) -> None:
    a, b = _crossing(3)
    vmax = np.array([1.0, 0.5, 2.0, 1.5, 0.8])
    tr = plan_transition(a, b, vmax, profile, synchronized)  # type: ignore[arg-type]
    t = np.linspace(0, tr.end_time, 20001)
    speed = np.linalg.norm(tr.velocity(t), axis=-1).max(axis=0)
    d = np.linalg.norm(b - a, axis=1)
    factor = 15 / 8 if profile == "min_jerk" else 1.0
    assert speed == pytest.approx(factor * d / tr.durations, rel=1e-6)
    assert tr.peak_speeds() == pytest.approx(speed, rel=1e-6)
    assert np.all(speed <= vmax * (1 + 1e-9))
    if not synchronized:  # every drone at its own limit
        assert speed == pytest.approx(vmax, rel=1e-6)
    # Velocity is the derivative of position, away from the linear profile's corners.
    corners = np.concatenate([[tr.start_time], tr.start_time + tr.durations])
    smooth = np.abs(t[:, None] - corners[None, :]).min(axis=1) > 2 * (t[1] - t[0])
    p = tr.position(t)
    fd = np.gradient(p, t, axis=0)[smooth]
    assert fd == pytest.approx(tr.velocity(t)[smooth], abs=1e-3)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize(
    ("profile", "synchronized"),
    [("linear", True), ("min_jerk", True), ("linear", False), ("min_jerk", False)],
)
def test_reported_separation_is_kept_independent_dense_check(
    seed: int, profile: str, synchronized: bool
) -> None:
    a, b = _crossing(seed)
    vmax = np.random.default_rng(100 + seed).uniform(0.5, 2.0, 5)
    tr = plan_transition(a, b, vmax, profile, synchronized)  # type: ignore[arg-type]
    sep = transition_separation(tr)
    dense, dt = _dense_min(tr)
    # Relative speed of a pair is at most the sum of their peak speeds.
    miss = 2 * tr.peak_speeds().max() * dt
    assert sep.exact == (synchronized or profile == "linear")
    # Never reports more separation than the drones have, nor much less.
    assert sep.min_distance - sep.error_bound <= dense + 1e-12
    assert sep.min_distance >= dense - miss - 1e-12
    if not sep.exact:
        assert 0 < sep.error_bound <= 1e-3


def test_exact_separation_finds_a_head_on_meeting() -> None:
    # Two drones swap places along x, a third far away: they meet at the midpoint.
    a = np.array([[0.0, 0, 5], [4.0, 0.3, 5], [0.0, 10, 5]])
    b = np.array([[4.0, 0, 5], [0.0, 0.3, 5], [0.0, 10, 5]])
    for profile in ("linear", "min_jerk"):
        tr = plan_transition(a, b, 1.0, profile, True)  # type: ignore[arg-type]
        assert transition_separation(tr).min_distance == pytest.approx(0.3)
    # With own speeds the slower one is still on its way: different speeds, same exact answer form.
    tr = plan_transition(a, b, np.array([1.0, 2.0, 1.0]), "linear", False)
    # They meet where 1 * t = 4 - 2 * t: t = 4/3, both at x = 4/3, 0.3 apart in y.
    assert transition_separation(tr).min_distance == pytest.approx(0.3)


def test_planner_feeds_the_transition_as_setpoints() -> None:
    a, b = _crossing(4)
    slot = assign(a, b, "capt")
    tr = plan_transition(a, b[slot], 1.0, "min_jerk", True, start_time=0.5)
    planner = TrajectoryPlanner(tr, yaw=0.25)
    state = np.zeros((5, 12))
    for t in (0.0, 0.5, 1.3, tr.end_time, tr.end_time + 1):
        sp = planner.setpoints(Inbox(t, state))
        assert sp.shape == (5, 4)
        assert sp[:, :3] == pytest.approx(tr.position(t))
        assert np.all(sp[:, 3] == 0.25)


def test_bad_input() -> None:
    a, b = _crossing(5)
    with pytest.raises(FormflightError, match="profile"):
        plan_transition(a, b, 1.0, "cubic")  # type: ignore[arg-type]
    with pytest.raises(FormflightError, match="positive"):
        plan_transition(a, b, 0.0)
    with pytest.raises(FormflightError, match=r"\(n, 3\)"):
        plan_transition(a[:, :2], b[:, :2], 1.0)
