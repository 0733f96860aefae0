"""Assignment after failures: which surviving drone flies to which slot.

Publication V reconfigures a swarm after several drones fail by assigning the
survivors to the slots of the new formation with a distance-optimal, a
time-optimal and a thin plate spline (TPS) method; the thesis describes only
the TPS energy, eq. (39). The publication's exact algorithm definitions are not
known here, so this module implements the standard methods its names point to:

``"distance"``
    Least total Euclidean distance, solved exactly as a rectangular linear
    assignment (``scipy.optimize.linear_sum_assignment``).
``"time"``
    Least maximum distance (every drone flies at the same speed, so the
    longest leg sets the reconfiguration time): exact bottleneck assignment by
    threshold search with a bipartite matching feasibility test, then the
    least total distance among the assignments under that bottleneck.
``"capt"``
    Least sum of squared distances (Turpin, Michael, Kumar, IJRR 2014), with
    :func:`capt_separation_ok` for their collision-free condition.
``"tps"``
    TPS point matching in the manner of TPS-RPM (Chui & Rangarajan, CVPR
    2000, thesis ref. [34]), then one drone per slot; it lives in
    :mod:`formflight.planning.tps` (:func:`~formflight.planning.tps.match_tps`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching
from scipy.spatial.distance import cdist, pdist

from formflight.errors import AssignmentError, FormflightError
from formflight.planning._sets import check_lam, check_sets, lsa, real_array
from formflight.planning.tps import match_tps

Method = Literal["distance", "time", "capt", "tps"]
METHODS: tuple[str, ...] = ("distance", "time", "capt", "tps")

__all__ = [
    "AssignmentCosts",
    "AssignmentError",
    "assign",
    "assignment_costs",
    "capt_separation_ok",
]


@dataclass(frozen=True)
class AssignmentCosts:
    """Costs of one assignment.

    Attributes
    ----------
    total_distance : float
        Sum of the drones' straight-line distances to their slots [m].
    max_distance : float
        Longest single distance [m].
    sum_squared : float
        Sum of squared distances [m^2].
    """

    total_distance: float
    max_distance: float
    sum_squared: float


def _check_assignment(assignment: object, n: int, m: int) -> np.ndarray:
    """A one-to-one drone -> slot index array (n,), every index in [0, m)."""
    a = real_array("assignment", assignment)
    if a.shape != (n,):
        raise AssignmentError(f"assignment must have shape ({n},), got {a.shape}")
    if np.any(a != np.round(a)) or np.any((a < 0) | (a >= m)):
        raise AssignmentError(f"assignment: slot indices must be integers in [0, {m})")
    idx = a.astype(int)
    if np.unique(idx).size != n:
        raise AssignmentError("assignment: a slot is given to two drones")
    return idx


def _matches_all(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]) -> bool:
    """Whether every drone can get its own slot using only the edges (rows, cols)."""
    graph = csr_matrix((np.ones(rows.size, dtype=np.int8), (rows, cols)), shape=shape)
    return bool(np.all(maximum_bipartite_matching(graph, perm_type="column") >= 0))


def _bottleneck(dist: np.ndarray) -> np.ndarray:
    """Least maximum distance, then least total distance under it (exact).

    The bottleneck is at least every drone's nearest slot distance (and every
    slot's nearest drone when all slots must be used). From that bound the
    threshold grows geometrically until a full matching exists; the edges
    under it are kept as a sparse list, and a binary search over their
    distinct lengths, each step a bipartite matching test on that list, finds
    the exact bottleneck edge. The tie-break is a least total distance
    assignment that may use only the edges up to the bottleneck.
    """
    n, m = dist.shape
    lo = float(dist.min(axis=1).max())
    if n == m:
        lo = max(lo, float(dist.min(axis=0).max()))
    top = float(dist.max())
    prev, thr = lo, lo
    while True:
        rows, cols = np.nonzero(dist <= thr)
        if _matches_all(rows, cols, dist.shape):
            break
        prev, thr = thr, min(top, thr + max(0.25 * thr, 1e-3 * top))
    weights = dist[rows, cols]
    # The bottleneck is one of the edge lengths in [prev, thr]; thr is feasible.
    candidates = np.unique(weights[weights >= prev])
    a, b = 0, candidates.size - 1
    while a < b:
        mid = (a + b) // 2
        keep = weights <= candidates[mid]
        if _matches_all(rows[keep], cols[keep], dist.shape):
            b = mid
        else:
            a = mid + 1
    threshold = float(candidates[a])
    # The tie-break: least total distance with every edge at most the bottleneck.
    # Edges above it cost more than any such assignment's total, so the dense
    # solver never takes one. (scipy's sparse min_weight_full_bipartite_matching
    # did the same on the sparse graph, but never returned on some lattice
    # instances with many equal distances.)
    cost = np.where(dist <= threshold, dist, n * threshold + 1.0 + dist)
    result = lsa(cost)
    if dist[np.arange(n), result].max() > threshold:
        raise FormflightError("bottleneck tie-break left the threshold; report this as a bug")
    return result


def assign(
    positions: np.ndarray,
    slots: np.ndarray,
    method: Method = "distance",
    lam: float = 0.0,
) -> np.ndarray:
    """Assign each drone to its own slot.

    Parameters
    ----------
    positions : ndarray (n, d)
        Drone positions [m], usually d = 3.
    slots : ndarray (m, d)
        Slot positions of the new formation [m], m >= n.
    method : {"distance", "time", "capt", "tps"}
        Least total distance, least maximum distance (ties broken by least
        total distance), least sum of squared distances, or TPS matching
        (:func:`match_tps`); see the module docstring.
    lam : float
        TPS regularisation :math:`\\lambda` of eq. (39), dimensionless; used by
        ``"tps"`` only.

    Returns
    -------
    ndarray (n,) of int
        Slot index of each drone; no slot is used twice.

    Raises
    ------
    AssignmentError
        (a ``ValueError``) on mismatched shapes, m < n, non-finite input, a
        negative or non-finite ``lam`` or an unknown method.
    """
    p, s = check_sets(positions, slots)
    lam = check_lam(lam)
    if method == "tps":
        return match_tps(p, s, lam=lam).assignment
    dist = cdist(p, s)
    if method == "distance":
        return lsa(dist)
    if method == "time":
        return _bottleneck(dist)
    if method == "capt":
        return lsa(dist**2)
    raise AssignmentError(f"unknown assignment method {method!r}")


def assignment_costs(
    positions: np.ndarray, slots: np.ndarray, assignment: np.ndarray
) -> AssignmentCosts:
    """Total, maximum and squared distances of an assignment.

    Parameters
    ----------
    positions : ndarray (n, d)
        Drone positions [m].
    slots : ndarray (m, d)
        Slot positions [m].
    assignment : ndarray (n,) of int
        Slot index of each drone.

    Returns
    -------
    AssignmentCosts
    """
    p, s = check_sets(positions, slots)
    a = _check_assignment(assignment, p.shape[0], s.shape[0])
    d = np.linalg.norm(s[a] - p, axis=1)
    return AssignmentCosts(float(d.sum()), float(d.max()), float(np.sum(d**2)))


def capt_separation_ok(
    positions: np.ndarray, slots: np.ndarray, assignment: np.ndarray, radius: float
) -> bool:
    """Whether starts and assigned goals meet the CAPT separation condition.

    Turpin, Michael and Kumar (IJRR 2014): with the least-sum-of-squares
    assignment and synchronized straight-line flights, no two robots of radius
    R collide if all starts, and all goals, are pairwise more than
    :math:`2\\sqrt{2} R` apart.

    Parameters
    ----------
    positions : ndarray (n, d)
        Start positions [m].
    slots : ndarray (m, d)
        Slot positions [m]; only the assigned ones are checked.
    assignment : ndarray (n,) of int
        Slot index of each drone.
    radius : float
        Drone radius R [m].

    Returns
    -------
    bool
    """
    p, s = check_sets(positions, slots)
    radius = check_lam(radius, "radius")
    goals = s[_check_assignment(assignment, p.shape[0], s.shape[0])]
    if p.shape[0] < 2:
        return True
    limit = 2.0 * np.sqrt(2.0) * radius
    return bool(pdist(p).min() > limit and pdist(goals).min() > limit)
