"""Input checks and the one-slot-per-drone solve shared by assignment and TPS matching."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from formflight.errors import AssignmentError

# Squared distances of coordinates up to this size stay finite in float64 (3 * (2e150)^2
# < 1.8e308); beyond it the costs overflow to inf and no assignment can be compared.
MAX_COORDINATE = 1e150


def real_array(name: str, values: object) -> np.ndarray:
    """``values`` as a float array, or an AssignmentError naming ``name``."""
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise AssignmentError(f"{name}: not an array of real numbers") from None
    if not np.all(np.isfinite(a)):
        raise AssignmentError(f"{name}: must be finite (no NaN or inf)")
    if a.size and np.abs(a).max() > MAX_COORDINATE:
        raise AssignmentError(f"{name}: coordinates must be at most {MAX_COORDINATE:g} in size")
    return a


def point_array(name: str, values: object, dims: tuple[int, ...] | None = None) -> np.ndarray:
    """A finite (k, d) point array; ``dims`` the allowed widths (None: any d >= 1)."""
    a = real_array(name, values)
    if a.ndim != 2 or a.shape[1] < 1 or (dims is not None and a.shape[1] not in dims):
        width = "d" if dims is None else " or ".join(str(d) for d in dims)
        raise AssignmentError(f"{name}: must be a (k, {width}) array, got shape {a.shape}")
    return a


def check_lam(lam: object, name: str = "lam") -> float:
    try:
        value = float(lam)  # type: ignore[arg-type]  # checked here
    except (TypeError, ValueError):
        raise AssignmentError(f"{name}: must be a real number, got {lam!r}") from None
    if not (np.isfinite(value) and value >= 0):
        raise AssignmentError(f"{name} must be non-negative, got {lam}")
    return value


def check_sets(positions: np.ndarray, slots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = real_array("positions", positions)
    s = real_array("slots", slots)
    if p.ndim != 2 or s.ndim != 2 or p.shape[1] != s.shape[1] or p.shape[1] < 1:
        raise AssignmentError(
            f"positions and slots must be (n, d) and (m, d) arrays, d >= 1, "
            f"got {p.shape} and {s.shape}"
        )
    n, m = p.shape[0], s.shape[0]
    if n == 0:
        raise AssignmentError("positions must hold at least one drone")
    if m < n:
        raise AssignmentError(f"fewer slots than drones: m = {m} < n = {n}")
    return p, s


def lsa(cost: np.ndarray) -> np.ndarray:
    """Each row's column in the least-cost one-to-one assignment (rows <= columns)."""
    rows, cols = linear_sum_assignment(cost)
    out = np.empty(cost.shape[0], dtype=int)
    out[rows] = cols
    return out
