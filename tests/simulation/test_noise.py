"""The counter-based noise: standard normal, and a pure function of its counters."""

from __future__ import annotations

import numba as nb
import numpy as np
from scipy import stats

from formflight.simulation.noise import normal


@nb.njit
def _draws(key, n_drone, n_step, channel):
    out = np.empty((n_drone, n_step))
    for i in range(n_drone):
        for k in range(n_step):
            out[i, k] = normal(key, i, k, channel)
    return out


def test_draws_are_standard_normal() -> None:
    x = _draws(np.uint64(12345), 20, 5000, 3).ravel()
    assert abs(x.mean()) < 0.01
    assert abs(x.std() - 1.0) < 0.01
    assert stats.kstest(x, "norm").pvalue > 1e-3


def test_draws_depend_only_on_their_counters() -> None:
    key = np.uint64(99)
    big = _draws(key, 50, 10, 1)
    small = _draws(key, 3, 10, 1)
    np.testing.assert_array_equal(big[:3], small)
    other_channel = _draws(key, 3, 10, 2)
    other_key = _draws(np.uint64(100), 3, 10, 1)
    assert not np.allclose(small, other_channel)
    assert not np.allclose(small, other_key)
    # Neighbouring counters are uncorrelated.
    assert abs(np.corrcoef(big[:, :-1].ravel(), big[:, 1:].ravel())[0, 1]) < 0.1
