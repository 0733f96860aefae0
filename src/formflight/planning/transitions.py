"""Transitions from an assignment: straight lines flown in sync, and their separation."""

from __future__ import annotations

import numpy as np

# Pairs handled per block, to bound memory at thousands of drones.
_BLOCK = 512


def synchronized_min_separation(starts: np.ndarray, goals: np.ndarray) -> float:
    r"""Least distance between any two drones flying straight lines that start and end together.

    Drone i is at :math:`p_i(s) = a_i + s (b_i - a_i)`, ``s`` in [0, 1] the
    shared progress. For a pair the distance is
    :math:`|\Delta a + s (\Delta b - \Delta a)|`, a quadratic in ``s`` whose
    minimum over [0, 1] has a closed form, so the result is exact (no
    sampling).

    Parameters
    ----------
    starts, goals : ndarray (n, 3)
        Start and goal of each drone [m].

    Returns
    -------
    float
        The least pairwise distance along the way [m]; inf for fewer than two drones.
    """
    a = np.asarray(starts, dtype=float)
    b = np.asarray(goals, dtype=float)
    n = a.shape[0]
    best = np.inf
    for lo in range(0, n, _BLOCK):
        da = a[lo : lo + _BLOCK, None, :] - a[None, :, :]  # (B, n, 3)
        dv = (b[lo : lo + _BLOCK, None, :] - b[None, :, :]) - da
        vv = np.einsum("ijk,ijk->ij", dv, dv)
        s = np.clip(-np.einsum("ijk,ijk->ij", da, dv) / np.where(vv > 0, vv, 1.0), 0.0, 1.0)
        d = np.linalg.norm(da + s[..., None] * dv, axis=-1)
        rows = np.arange(lo, min(lo + _BLOCK, n))
        d[rows - lo, rows] = np.inf  # a drone with itself
        best = min(best, float(d.min(initial=np.inf)))
    return best
