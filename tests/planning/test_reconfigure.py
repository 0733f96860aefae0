"""Reconfiguration assignment: brute-force oracles, TPS interpolation and affine exactness."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from formflight.planning.assignment import (
    AssignmentError,
    assign,
    assignment_costs,
    capt_separation_ok,
)
from formflight.planning.tps import apply_tps, fit_tps, match_tps

# (n, m): square up to n = 7, rectangular m = n + 2 up to n = 5.
SIZES = [(1, 1), (3, 3), (5, 5), (7, 7), (1, 3), (3, 5), (5, 7)]
SEEDS = [0, 1, 2]


def _instance(n: int, m: int, seed: int, lattice: bool) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    if lattice:
        # Integer coordinates make equal distances (ties) common.
        return (
            rng.integers(0, 3, (n, 3)).astype(float),
            rng.integers(0, 3, (m, 3)).astype(float),
        )
    return rng.uniform(-5.0, 5.0, (n, 3)), rng.uniform(-5.0, 5.0, (m, 3))


def _brute(positions: np.ndarray, slots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances (k, n) of every injective assignment, by enumeration."""
    n, m = positions.shape[0], slots.shape[0]
    perms = np.array(list(itertools.permutations(range(m), n)))
    dist = np.linalg.norm(positions[:, None, :] - slots[None, :, :], axis=2)
    return perms, dist[np.arange(n), perms]


def _valid(a: np.ndarray, n: int, m: int) -> bool:
    return a.shape == (n,) and len(set(a.tolist())) == n and bool(np.all((a >= 0) & (a < m)))


@pytest.mark.parametrize("lattice", [False, True])
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n,m", SIZES)
def test_combinatorial_methods_equal_brute_force(n, m, seed, lattice):
    p, s = _instance(n, m, seed, lattice)
    _, legs = _brute(p, s)
    totals, maxima, squares = legs.sum(axis=1), legs.max(axis=1), (legs**2).sum(axis=1)

    dist_cost = assignment_costs(p, s, assign(p, s, "distance"))
    time_a = assign(p, s, "time")
    time_cost = assignment_costs(p, s, time_a)
    capt_cost = assignment_costs(p, s, assign(p, s, "capt"))
    for method in ("distance", "time", "capt"):
        assert _valid(assign(p, s, method), n, m)

    assert dist_cost.total_distance == pytest.approx(totals.min(), rel=1e-12, abs=1e-12)
    assert time_cost.max_distance == pytest.approx(maxima.min(), rel=1e-12, abs=1e-12)
    assert capt_cost.sum_squared == pytest.approx(squares.min(), rel=1e-12, abs=1e-12)
    at_bottleneck = np.isclose(maxima, maxima.min(), rtol=1e-12, atol=1e-12)
    assert time_cost.total_distance == pytest.approx(
        totals[at_bottleneck].min(), rel=1e-12, abs=1e-12
    )


def test_time_differs_from_distance_on_a_known_case():
    # Drones at 0 and 1 on a line, slots at 1 and 2: least total is a tie (2 either way),
    # least maximum is drone 0 -> 1, drone 1 -> 2 (max 1, not 2).
    p = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    s = np.array([[1.0, 0, 0], [2.0, 0, 0]])
    np.testing.assert_array_equal(assign(p, s, "time"), [0, 1])
    assert assignment_costs(p, s, assign(p, s, "distance")).total_distance == pytest.approx(2.0)


def test_capt_separation_condition():
    p = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    s = np.array([[0.0, 5, 0], [1.0, 5, 0]])
    a = assign(p, s, "capt")
    # Spacing 1 m: ok for R < 1 / (2 sqrt 2) = 0.3536 m, not above.
    assert capt_separation_ok(p, s, a, radius=0.35)
    assert not capt_separation_ok(p, s, a, radius=0.36)


@pytest.mark.parametrize("d", [2, 3])
def test_fit_tps_interpolates_at_lam_zero(d):
    rng = np.random.default_rng(10 + d)
    src = rng.uniform(-3.0, 3.0, (12, d))
    dst = rng.uniform(-3.0, 3.0, (12, d))
    warp = fit_tps(src, dst, lam=0.0)
    np.testing.assert_allclose(apply_tps(warp, src), dst, atol=1e-9)
    np.testing.assert_allclose(warp(src), dst, atol=1e-9)


@pytest.mark.parametrize("d", [2, 3])
def test_fit_tps_reproduces_affine_map(d):
    rng = np.random.default_rng(20 + d)
    A = rng.normal(size=(d, d)) + 2.0 * np.eye(d)
    b = rng.normal(size=d)
    src = rng.uniform(-3.0, 3.0, (10, d))
    warp = fit_tps(src, src @ A.T + b, lam=0.0)
    new = rng.uniform(-6.0, 6.0, (25, d))
    np.testing.assert_allclose(apply_tps(warp, new), new @ A.T + b, atol=1e-8)
    np.testing.assert_allclose(warp.weights, 0.0, atol=1e-9)


def test_fit_tps_smooths_with_lam():
    # A large lam drives the warp towards the least-squares affine fit: residuals at the
    # control points grow, and the kernel weights shrink.
    rng = np.random.default_rng(3)
    src = rng.uniform(-1.0, 1.0, (15, 2))
    dst = src + 0.2 * rng.normal(size=src.shape)
    exact = fit_tps(src, dst, lam=0.0)
    smooth = fit_tps(src, dst, lam=100.0)
    assert np.abs(smooth.weights).max() < 0.1 * np.abs(exact.weights).max()
    assert np.linalg.norm(smooth(src) - dst) > 1e-3


def test_fit_tps_rejects_degenerate_control_points():
    line = np.column_stack([np.arange(5.0), np.zeros(5)])
    with pytest.raises(AssignmentError, match="span"):
        fit_tps(line, line)
    flat = np.column_stack([np.random.default_rng(0).uniform(size=(6, 2)), np.zeros(6)])
    with pytest.raises(ValueError, match="2D"):
        fit_tps(flat, flat)


def _grid(rows: int, cols: int, spacing: float = 2.0, z: float = 10.0) -> np.ndarray:
    xx, yy = np.meshgrid(np.arange(cols) * spacing, np.arange(rows) * spacing)
    return np.column_stack([xx.ravel(), yy.ravel(), np.full(xx.size, z)])


@pytest.mark.parametrize("seed", SEEDS)
def test_tps_valid_on_random_instances(seed):
    rng = np.random.default_rng(seed)
    for n, m in [(6, 6), (6, 9), (10, 12)]:
        p = rng.uniform(-5.0, 5.0, (n, 3))
        s = rng.uniform(-5.0, 5.0, (m, 3))
        result = match_tps(p, s)
        assert result.dims == 3
        assert _valid(result.assignment, n, m)


@pytest.mark.parametrize("failed", [[0], [4, 7], [1, 5, 10, 13]])
def test_tps_valid_on_grid_minus_failed_drones(failed):
    slots = _grid(4, 4)
    survivors = np.delete(slots, failed, axis=0)
    result = match_tps(survivors, slots)
    assert result.dims == 2
    assert _valid(result.assignment, survivors.shape[0], slots.shape[0])
    assert _valid(assign(survivors, slots, "tps", lam=0.1), survivors.shape[0], slots.shape[0])


@pytest.mark.parametrize("offset", [[0.7, -0.4, 0.0], [15.0, 9.0, 0.0], [3.0, 2.0, 1.5]])
def test_tps_recovers_identity_under_translation(offset):
    rng = np.random.default_rng(7)
    slots = _grid(3, 4) + rng.uniform(-0.3, 0.3, (12, 3)) * [1, 1, 0]
    positions = slots + np.asarray(offset)
    np.testing.assert_array_equal(assign(positions, slots, "tps"), np.arange(12))
    # 3D formation (z varies): also recovered.
    slots3 = slots + rng.uniform(-1.0, 1.0, (12, 3)) * [0, 0, 1]
    result = match_tps(slots3 + np.asarray(offset), slots3)
    assert result.dims == 3
    np.testing.assert_array_equal(result.assignment, np.arange(12))


@pytest.mark.parametrize("method", ["distance", "time", "capt", "tps"])
def test_every_method_rejects_fewer_slots_than_drones(method):
    p = np.zeros((4, 3)) + np.arange(4)[:, None]
    with pytest.raises(ValueError, match="fewer slots than drones"):
        assign(p, p[:3], method)


def test_rejects_unknown_method_and_bad_shapes():
    p = np.eye(3)
    with pytest.raises(ValueError, match="unknown"):
        assign(p, p, "fastest")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="arrays"):
        assign(p, p[:, :2])


def test_time_on_a_lattice_with_many_equal_distances_is_exact() -> None:
    # A hex lattice with 7 of 37 drones gone: scipy's sparse matching once never
    # returned on this tie-break. Check it against a plain scan of every
    # distance as a threshold, each tested with a full matching.
    from formflight.planning.shapes import formation

    p = formation("hex", 37, 1.5, np.array([0.0, 0.0, 6.0]))
    s = np.delete(p, [2, 7, 13, 14, 19, 20, 32], axis=0)
    slots = formation("hex", 30, 1.5, s.mean(axis=0))
    a = assign(s, slots, "time")
    assert sorted(a) == list(range(30))
    d = np.linalg.norm(s[:, None] - slots[None], axis=-1)
    best = min(
        t for t in np.unique(d) if _full_matching_under(d, t)
    )  # the least threshold that admits a one-to-one assignment
    assert d[np.arange(30), a].max() == pytest.approx(best)
    # And the least total among assignments under it, by a dense solve with the
    # other edges forbidden.
    from scipy.optimize import linear_sum_assignment

    r, c = linear_sum_assignment(np.where(d <= best + 1e-12, d, 1e6))
    assert d[np.arange(30), a].sum() == pytest.approx(d[r, c].sum())


def _full_matching_under(d: np.ndarray, t: float) -> bool:
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import maximum_bipartite_matching

    match = maximum_bipartite_matching(csr_matrix(d <= t + 1e-12), perm_type="column")
    return bool(np.all(match >= 0))
