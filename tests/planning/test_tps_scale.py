"""TPS matching at scale: the reduced-centre fit, the truncated Sinkhorn, warped grids."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import logsumexp

from formflight.planning.sinkhorn import barycentres, soft_correspondence
from formflight.planning.tps import (
    TpsBasis,
    farthest_point_centres,
    fit_tps,
    fit_tps_reduced,
    match_tps,
)


@pytest.mark.parametrize("lam", [0.0, 0.1, 10.0])
@pytest.mark.parametrize("d", [2, 3])
def test_reduced_fit_with_all_centres_equals_exact_fit(d, lam):
    rng = np.random.default_rng(30 + d)
    src = rng.uniform(-3.0, 3.0, (25, d))
    dst = src + rng.normal(scale=0.5, size=src.shape)
    exact = fit_tps(src, dst, lam=lam)
    reduced = fit_tps_reduced(src, dst, src, lam=lam)
    new = rng.uniform(-4.0, 4.0, (40, d))
    np.testing.assert_allclose(reduced(new), exact(new), atol=1e-8)
    np.testing.assert_allclose(reduced.weights, exact.weights, atol=1e-8)
    np.testing.assert_allclose(reduced.affine, exact.affine, atol=1e-8)


def _constrained_least_squares(src, dst, centres, lam):
    """Oracle: min |y - U w - P a|^2 + lam w^T K w, P_c^T w = 0, by its KKT system."""
    d = src.shape[1]

    def kernel(a, b):
        r = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
        if d == 2:
            return np.where(r > 0, r**2 * np.log(np.where(r > 0, r, 1.0)), 0.0)
        return -r

    k = centres.shape[0]
    design = np.hstack([kernel(src, centres), np.ones((len(src), 1)), src])
    bend = np.zeros((k + d + 1, k + d + 1))
    bend[:k, :k] = kernel(centres, centres)
    side = np.zeros((d + 1, k + d + 1))
    side[:, :k] = np.hstack([np.ones((k, 1)), centres]).T
    kkt = np.block([[design.T @ design + lam * bend, side.T], [side, np.zeros((d + 1, d + 1))]])
    rhs = np.vstack([design.T @ dst, np.zeros((d + 1, d))])
    sol = np.linalg.solve(kkt, rhs)
    return sol[:k], sol[k : k + d + 1]


@pytest.mark.parametrize("lam", [0.0, 0.5])
@pytest.mark.parametrize("d", [2, 3])
def test_reduced_fit_with_subset_solves_the_constrained_least_squares(d, lam):
    rng = np.random.default_rng(40 + d)
    src = rng.uniform(-2.0, 2.0, (60, d))
    dst = src + 0.3 * np.sin(src[:, ::-1])
    centres = src[farthest_point_centres(src, 15)]
    weights, affine = _constrained_least_squares(src, dst, centres, lam)
    warp = fit_tps_reduced(src, dst, centres, lam=lam)
    np.testing.assert_allclose(warp.weights, weights, atol=1e-7)
    np.testing.assert_allclose(warp.affine, affine, atol=1e-7)
    # The values at the control points, as the annealing loop uses them, are the same warp.
    basis = TpsBasis.build(src, centres)
    np.testing.assert_allclose(basis.values(dst, lam), warp(src), atol=1e-9)


@pytest.mark.parametrize("d", [2, 3])
def test_reduced_fit_reproduces_affine_map(d):
    rng = np.random.default_rng(50 + d)
    A = rng.normal(size=(d, d)) + 2.0 * np.eye(d)
    b = rng.normal(size=d)
    src = rng.uniform(-3.0, 3.0, (80, d))
    warp = fit_tps_reduced(src, src @ A.T + b, src[farthest_point_centres(src, 12)])
    new = rng.uniform(-6.0, 6.0, (25, d))
    np.testing.assert_allclose(warp(new), new @ A.T + b, atol=1e-8)
    np.testing.assert_allclose(warp.weights, 0.0, atol=1e-8)


def test_farthest_point_centres_are_greedy_and_distinct():
    pts = np.random.default_rng(5).uniform(size=(200, 3))
    idx = farthest_point_centres(pts, 20)
    assert len(set(idx.tolist())) == 20
    for i in range(1, 20):
        gap = np.min(np.linalg.norm(pts[:, None] - pts[idx[:i]][None], axis=2), axis=1)
        assert gap[idx[i]] == pytest.approx(gap.max())


def _dense_sinkhorn(points, slots, t, sweeps=20000):
    """Oracle: log-domain Sinkhorn on every pair, outlier row of mass m - n, to convergence."""
    n, m = points.shape[0], slots.shape[0]
    log_k = -np.sum((points[:, None] - slots[None]) ** 2, axis=2) / t
    log_a = np.zeros(n)
    if m > n:
        log_k = np.vstack([log_k, np.zeros((1, m))])
        log_a = np.append(log_a, np.log(m - n))
    f, g = np.zeros(log_k.shape[0]), np.zeros(m)
    for _ in range(sweeps):
        f = log_a - logsumexp(log_k + g[None, :], axis=1)
        g = -logsumexp(log_k + f[:, None], axis=0)
        plan = np.exp(log_k + f[:, None] + g[None, :])
        if np.max(np.abs(plan.sum(axis=1) - np.exp(log_a))) < 1e-12:
            break
    return plan


@pytest.mark.parametrize("t", [0.5, 0.1, 0.05])
@pytest.mark.parametrize("n,m", [(9, 9), (8, 12)])
def test_truncated_sinkhorn_equals_dense(n, m, t):
    rng = np.random.default_rng(n + m)
    points, slots = rng.uniform(-1.0, 1.0, (n, 2)), rng.uniform(-1.0, 1.0, (m, 2))
    dense = _dense_sinkhorn(points, slots, t)
    full = soft_correspondence(points, slots, t, sweeps=20000, tol=1e-12, cutoff=np.inf)
    np.testing.assert_allclose(full.plan.toarray(), dense, atol=1e-9)
    # Dropping entries below exp(-12) of their column's largest moves no entry by more
    # than n * exp(-12) (6e-6 here), the mass the truncation can remove from a column.
    cut = soft_correspondence(points, slots, t, sweeps=20000, tol=1e-12, cutoff=12.0)
    np.testing.assert_allclose(cut.plan.toarray(), dense, atol=(n + 1) * np.exp(-12.0 + 2.0))
    assert cut.row_error < 1e-12
    np.testing.assert_allclose(cut.plan.sum(axis=0), 1.0, atol=1e-12)
    targets = barycentres(cut, slots, n)
    expected = dense[:n] @ slots / dense[:n].sum(axis=1)[:, None]
    np.testing.assert_allclose(targets, expected, atol=1e-4)


def test_sinkhorn_recovers_from_bad_warm_start():
    # Row potentials far off empty the drones' rows of the truncated kernel and push the
    # scalings out of range: the fallback entries and the rebuilds still reach the plan.
    rng = np.random.default_rng(8)
    points, slots = rng.uniform(-1.0, 1.0, (10, 2)), rng.uniform(-1.0, 1.0, (13, 2))
    t = 0.01
    bad = np.zeros(11)
    bad[:4] = -50.0
    got = soft_correspondence(points, slots, t, f=bad, sweeps=50000, tol=1e-12)
    np.testing.assert_allclose(got.plan.toarray(), _dense_sinkhorn(points, slots, t), atol=1e-4)


def _warped_grid(d, side, bend, turn, seed=0):
    """A grid and its image rotated by ``turn``, scaled by 1.3, bent and jittered, shuffled."""
    rng = np.random.default_rng(seed)
    axes = [np.arange(side, dtype=float)] * d
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, d)
    grid -= grid.mean(axis=0)
    rot = np.eye(d)
    rot[:2, :2] = [[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]]
    image = 1.3 * grid @ rot.T
    image[:, 1] += bend * side * np.sin(np.pi * grid[:, 0] / side)
    image += rng.uniform(-0.02, 0.02, image.shape)
    order = rng.permutation(len(grid))
    return grid, image[order], np.argsort(order)


@pytest.mark.parametrize(
    "d,side,centres",
    [(2, 12, 40), (3, 7, 150)],  # 144 drones on 40 centres; 343 drones on 150
)
def test_reduced_tps_matches_a_bent_grid_to_its_true_correspondence(d, side, centres):
    grid, image, truth = _warped_grid(d, side, bend=0.1, turn=0.1)
    assert grid.shape[0] > centres  # the reduced fit is in use
    result = match_tps(grid, image, max_centres=centres)
    np.testing.assert_array_equal(result.assignment, truth)
    again = match_tps(grid, image, max_centres=centres)
    np.testing.assert_array_equal(again.warped, result.warped)  # deterministic
    np.testing.assert_allclose(result.correspondence.sum(axis=1), 1.0, atol=1e-12)


def test_tps_on_more_slots_than_drones_at_scale():
    rng = np.random.default_rng(11)
    slots = rng.uniform(-10.0, 10.0, (400, 3))
    drones = slots[rng.choice(400, 300, replace=False)] + rng.normal(scale=0.05, size=(300, 3))
    a = match_tps(drones, slots, lam=0.1).assignment
    assert len(set(a.tolist())) == 300 and a.min() >= 0 and a.max() < 400
