"""Separation and collision episodes against brute force over all pairs."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from formflight.metrics import separation
from formflight.metrics.separation import collision_count, separation_over_time


def _random_walk(rng, n_t, n, box, step):
    start = rng.uniform(0.0, box, size=(1, n, 3))
    return start + np.cumsum(rng.normal(0.0, step, size=(n_t, n, 3)), axis=0)


def _brute(positions, distance):
    """Min separation per sample and episode count, pair by pair with plain loops."""
    n_t, n = positions.shape[:2]
    sep = np.full(n_t, np.inf)
    episodes = 0
    for i, j in itertools.combinations(range(n), 2):
        was_close = False
        for k in range(n_t):
            dist = float(np.sqrt(np.sum((positions[k, i] - positions[k, j]) ** 2)))
            if not np.isfinite(dist):
                was_close = False
                continue
            sep[k] = min(sep[k], dist)
            close = dist < distance
            episodes += close and not was_close
            was_close = close
    return sep, episodes


@pytest.mark.parametrize("n", [2, 12, separation.BRUTE_FORCE_MAX + 1, 200])
def test_matches_brute_force_on_random_walks(n):
    rng = np.random.default_rng(n)
    n_t = 25 if n > 100 else 40
    box = n ** (1 / 3)  # dense enough for contacts to come and go
    positions = _random_walk(rng, n_t, n, box, 0.15)
    positions[3, 1] = np.nan  # a diverged sample takes part in no pair
    want_sep, want_count = _brute(positions, 0.6)
    assert want_count > 0
    np.testing.assert_allclose(separation_over_time(positions), want_sep, rtol=1e-12)
    assert collision_count(positions, 0.6) == want_count


@pytest.mark.parametrize("n_far", [0, 100])  # 0: all-pairs path, 100: KD-tree path
def test_episode_counting(n_far):
    # Two drones at distances 0.1, 0.1, 1, 0.1, 1, 0.5 (not < 0.5), 0.1 of a 0.5 m threshold.
    gaps = np.array([0.1, 0.1, 1.0, 0.1, 1.0, 0.5, 0.1])
    pair = np.zeros((gaps.size, 2, 3))
    pair[:, 1, 0] = gaps
    far = 100.0 * np.arange(1, n_far + 1)[None, :, None] * np.ones((gaps.size, 1, 3))
    positions = np.concatenate([pair, far], axis=1)
    assert collision_count(positions, 0.5) == 3
    np.testing.assert_allclose(separation_over_time(positions), gaps)


def test_fewer_than_two_drones():
    assert np.all(np.isinf(separation_over_time(np.zeros((5, 1, 3)))))
    assert collision_count(np.zeros((5, 1, 3)), 1.0) == 0


def test_coincident_drones_have_zero_separation():
    rng = np.random.default_rng(1)
    positions = rng.uniform(0.0, 50.0, size=(3, 150, 3))
    positions[:, 7] = positions[:, 42]
    np.testing.assert_array_equal(separation_over_time(positions), 0.0)
    assert collision_count(positions, 1e-6) == 1
