"""Distances between drones: minimum separation over time and collision episodes.

Small swarms take all pairs at once; larger ones a cell list per sample
(``metrics.cells``, compiled), so the cost grows as N log N per sample, not
N^2. Non-finite positions (a diverged drone) take part in no pair.
"""

from __future__ import annotations

import numpy as np

from formflight.errors import InvalidArgumentError
from formflight.metrics import cells

# Up to this many drones all pairs are cheaper than sorting them into cells.
BRUTE_FORCE_MAX = 64


def separation_over_time(positions: np.ndarray) -> np.ndarray:
    r"""Smallest distance between any two drones at each sample.

    Parameters
    ----------
    positions : ndarray (T, N, 3)
        World positions [m].

    Returns
    -------
    ndarray (T,)
        :math:`\min_{i<j} \|p_i(t) - p_j(t)\|` [m]; inf where fewer than two
        drones have finite positions.
    """
    p = _check(positions)
    if p.shape[1] <= BRUTE_FORCE_MAX:
        dist = _pair_distances(p)
        return dist.min(axis=1, initial=np.inf)
    least, _, _ = cells.scan_samples(p, 0.0)
    return least


def collision_count(positions: np.ndarray, collision_distance: float) -> int:
    """Number of contact episodes: pair-entries into distance < ``collision_distance``.

    A pair counts once each time its distance goes from ``>= collision_distance``
    at one sample to ``< collision_distance`` at the next; a pair already closer
    at the first sample counts once.

    Parameters
    ----------
    positions : ndarray (T, N, 3)
        World positions [m].
    collision_distance : float
        Centre distance below which two drones touch [m].

    Returns
    -------
    int
        Total episodes over all pairs.
    """
    p = _check(positions)
    n = p.shape[1]
    if n <= BRUTE_FORCE_MAX:
        close = _pair_distances(p) < collision_distance
        if close.shape[0] == 0:
            return 0
        return int(close[0].sum() + (close[1:] & ~close[:-1]).sum())
    _, onsets, _ = cells.scan_samples(p, collision_distance)
    return onsets


def _pair_distances(p: np.ndarray) -> np.ndarray:
    """Distances of all pairs i < j per sample, ``(T, N (N - 1) / 2)`` [m]; inf if non-finite."""
    i, j = np.triu_indices(p.shape[1], k=1)
    dist = np.linalg.norm(p[:, i] - p[:, j], axis=-1)
    return np.where(np.isfinite(dist), dist, np.inf)


def _check(positions: np.ndarray) -> np.ndarray:
    """Positions as a float array, shape checked to be ``(T, N, 3)``."""
    p = np.asarray(positions, dtype=float)
    if p.ndim != 3 or p.shape[-1] != 3:
        raise InvalidArgumentError(f"expected positions of shape (T, N, 3), got {p.shape}")
    return p
