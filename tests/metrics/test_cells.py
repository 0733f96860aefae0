"""The cell list against brute force over all pairs (scipy's pdist)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import pdist

from formflight.metrics import cells


def _brute_min(points: np.ndarray) -> float:
    finite = points[np.isfinite(points).all(axis=1)]
    return float(pdist(finite).min()) if len(finite) >= 2 else np.inf


def _brute_pairs(points: np.ndarray, distance: float) -> np.ndarray:
    n = len(points)
    keys = [
        i * n + j
        for i, j in itertools.combinations(range(n), 2)
        if np.linalg.norm(points[i] - points[j]) < distance
    ]
    return np.array(sorted(keys), dtype=np.int64)


swarms = st.builds(
    lambda seed, n, box, flat, holes: _swarm(seed, n, box, flat, holes),
    st.integers(0, 2**32 - 1),
    st.integers(0, 60),
    st.sampled_from([0.5, 3.0, 50.0]),
    st.booleans(),
    st.integers(0, 3),
)


def _swarm(seed: int, n: int, box: float, flat: bool, holes: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    p = rng.uniform(0.0, box, (n, 3))
    if flat:
        p[:, 2] = 5.0  # a formation in one plane: the cells are one layer thick
    if n >= 2:
        p[rng.integers(0, n)] = p[rng.integers(0, n)]  # maybe two coincident drones
    for i in rng.integers(0, max(n, 1), holes if n else 0):
        p[i] = np.nan  # a diverged drone takes part in no pair
    return p


@settings(max_examples=150, deadline=None)
@given(swarms, st.floats(0.0, 3.0) | st.none())
def test_the_least_distance_is_pdists(points, guess):
    assert cells.min_distance(points, guess) == _brute_min(points)


@settings(max_examples=150, deadline=None)
@given(swarms, st.floats(0.01, 4.0))
def test_the_close_pairs_are_those_of_all_pairs(points, distance):
    np.testing.assert_array_equal(
        cells.close_pairs(points, distance), _brute_pairs(points, distance)
    )


@pytest.mark.parametrize("n", [500, 3000])
def test_a_large_grid_with_a_jittered_pair_matches_pdist(n):
    rng = np.random.default_rng(n)
    side = int(np.ceil(np.sqrt(n)))
    grid = np.array([(2.0 * (i % side), 2.0 * (i // side), 5.0) for i in range(n)])
    grid += rng.normal(0.0, 0.05, grid.shape)
    assert cells.min_distance(grid) == _brute_min(grid)
    close = np.flatnonzero(pdist(grid) < 1.9)
    assert cells.close_pairs(grid, 1.9).size == close.size


def _brute_close(points: np.ndarray, distance: float) -> set[tuple[int, int]]:
    n = len(points)
    return {
        (i, j)
        for i, j in itertools.combinations(range(n), 2)
        if np.linalg.norm(points[i] - points[j]) < distance
    }


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(2, 30),
    st.sampled_from([1e-4, 0.02, 0.3]),
    st.floats(0.05, 1.5),
    st.integers(1, 9),
)
def test_a_moving_swarm_scanned_in_chunks_has_pdists_distances_and_onsets(
    seed, n, step, distance, chunk
):
    # Random walks, some points lost (NaN) for a while and back: the neighbour list kept
    # from sample to sample and chunk to chunk must give what all pairs give at every sample.
    rng = np.random.default_rng(seed)
    samples = 24
    walk = rng.uniform(0.0, 2.0, (n, 3)) + np.cumsum(rng.normal(0.0, step, (samples, n, 3)), 0)
    for _ in range(rng.integers(0, 3)):
        a = rng.integers(0, samples)
        walk[a : a + rng.integers(1, 6), rng.integers(0, n)] = np.nan
    want_least = [_brute_min(p) for p in walk]
    close = [_brute_close(p, distance) for p in walk]
    want_onsets = len(close[0]) + sum(len(b - a) for a, b in itertools.pairwise(close))
    least, onsets, memory = [], 0, None
    for a in range(0, samples, chunk):
        got, count, memory = cells.scan_samples(walk[a : a + chunk], distance, memory)
        least.extend(got.tolist())
        onsets += count
    assert least == want_least
    assert onsets == want_onsets
    assert memory.previous.tolist() == sorted(i * n + j for i, j in close[-1])


def test_a_slowly_moving_grid_keeps_its_neighbour_list_and_pdists_answers():
    # 1,000 points 2 m apart drifting 1 mm a sample: one list serves all 40 samples.
    rng = np.random.default_rng(7)
    grid = np.array([(2.0 * (i % 10), 2.0 * (i // 10 % 10), 2.0 * (i // 100)) for i in range(1000)])
    walk = (
        grid
        + rng.normal(0.0, 0.05, grid.shape)
        + np.cumsum(rng.normal(0.0, 1e-3, (40, 1000, 3)), 0)
    )
    _, _, memory = cells.scan_samples(walk[:1], 1.0)
    least, _, after = cells.scan_samples(walk[1:], 1.0, memory)
    assert np.shares_memory(after.reference, memory.reference)
    assert after.first.size > 0
    assert least.tolist() == [_brute_min(p) for p in walk[1:]]
