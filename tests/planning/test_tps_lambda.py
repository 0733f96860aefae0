"""TPS matching: lam changes the assignment the way the energy of eq. (39) says.

For an assignment ``a`` (drone i to slot a(i)) the TPS energy of eq. (39),
minimised over the warp, is

.. math:: E_a(\\lambda) = \\min_f \\sum_i |x_{a(i)} - f(v_i)|^2 + \\lambda J(f),

with ``J(f) = w^T K w`` for the 2D kernel ``U(r) = r^2 log r`` (the module's
convention, eq. (39)'s integral up to a constant factor), in the matcher's
dimensionless units (coordinates over the slots' RMS radius about their
centroid, ``docs/reconfiguration.md``). Two independent ways to compute it:

- scipy's ``RBFInterpolator(kernel="thin_plate_spline", smoothing=lam)``
  solves the same smoothing problem, ``(K + lam I) w + P c = y``, so the
  residual is ``r = lam w`` and ``E = |r|^2 + r^T K r / lam``;
- the closed form: with ``Q`` an orthonormal basis of the null space of
  ``P^T`` (``P = [1, v]``), ``E = lam tr(y^T Q (Q^T (K + lam I) Q)^{-1} Q^T y)``;
  as lam -> 0, ``E / lam`` tends to the bending energy of the interpolant,
  ``J_0 = tr(y^T Q (Q^T K Q)^{-1} Q^T y)``.

At lam = 0 every assignment is interpolated exactly (E = 0), so lam -> 0
ranks assignments by J_0; a large lam ranks them by how nearly affine they
are. TPS-RPM is a local method, not a global minimiser of E (on some bent
grids its large-lam choice has the higher energy), so the instance below is
one where the matcher's two choices are clear: a 4 x 4 grid bent sideways by
a sine.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import RBFInterpolator
from scipy.linalg import null_space
from scipy.spatial.distance import cdist

from formflight.planning.assignment import assign
from formflight.planning.tps import match_tps

LARGE = 10.0  # the largest lam of the benchmark's lambda study


def _bent_grid() -> tuple[np.ndarray, np.ndarray]:
    """Drones on a 4 x 4 unit grid; slot i is drone i's image under x += 0.9 sin(1.5 y)."""
    v = np.array([(i, j) for j in range(4) for i in range(4)], dtype=float)
    x = np.column_stack([v[:, 0] + 0.9 * np.sin(1.5 * v[:, 1]), v[:, 1]])
    return v, x


def _unit(v: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both sets over the slots' RMS radius about their centroid (the matcher's units)."""
    centre = x.mean(axis=0)
    scale = np.sqrt(np.mean(np.sum((x - centre) ** 2, axis=1)))
    return (v - centre) / scale, (x - centre) / scale


def _kernel(v: np.ndarray) -> np.ndarray:
    r = cdist(v, v)
    return np.where(r > 0, r**2 * np.log(np.where(r > 0, r, 1.0)), 0.0)


def _null_basis(v: np.ndarray) -> np.ndarray:
    return null_space(np.column_stack([np.ones(len(v)), v]).T)


def energy_closed_form(v: np.ndarray, y: np.ndarray, lam: float) -> float:
    """``E(lam)`` of warping ``v`` onto ``y``, from the null-space closed form."""
    q = _null_basis(v)
    inner = q.T @ (_kernel(v) + lam * np.eye(len(v))) @ q
    return float(lam * np.trace(y.T @ q @ np.linalg.solve(inner, q.T @ y)))


def energy_scipy(v: np.ndarray, y: np.ndarray, lam: float) -> float:
    """``E(lam)`` from scipy's smoothing thin plate spline: its residual is ``lam w``."""
    fit = RBFInterpolator(v, y, kernel="thin_plate_spline", smoothing=lam, degree=1)
    r = y - fit(v)
    return float(np.sum(r**2) + np.trace(r.T @ _kernel(v) @ r) / lam)


def bending_of_interpolant(v: np.ndarray, y: np.ndarray) -> float:
    """``J_0``: the bending energy of the lam = 0 spline through ``y``, the lam -> 0 rank."""
    q = _null_basis(v)
    return float(np.trace(y.T @ q @ np.linalg.solve(q.T @ _kernel(v) @ q, q.T @ y)))


def test_the_two_energy_oracles_agree() -> None:
    v, x = _unit(*_bent_grid())
    rng = np.random.default_rng(3)
    for lam in (1e-3, 0.1, 1.0, LARGE, 1e3):
        y = x[rng.permutation(len(x))]
        assert energy_scipy(v, y, lam) == pytest.approx(energy_closed_form(v, y, lam), rel=1e-8)
    # And E / lam tends to the interpolant's bending energy as lam -> 0.
    assert energy_closed_form(v, x, 1e-7) / 1e-7 == pytest.approx(
        bending_of_interpolant(v, x), rel=1e-5
    )


@pytest.mark.parametrize("call", ["assign", "match_tps"])
def test_a_large_lam_changes_the_assignment_as_the_energy_says(call: str) -> None:
    positions, slots = _bent_grid()

    def tps(lam: float) -> np.ndarray:
        if call == "assign":
            return assign(positions, slots, "tps", lam=lam)
        return match_tps(positions, slots, lam=lam).assignment

    free, stiff = tps(0.0), tps(LARGE)
    assert not np.array_equal(free, stiff)  # lam decides something here
    v, x = _unit(positions, slots)
    # lam = 0: the grid's own bent correspondence (slot i for drone i, by construction),
    # whose interpolant bends less than the large-lam choice's: the lam -> 0 ranking.
    np.testing.assert_array_equal(free, np.arange(len(positions)))
    assert bending_of_interpolant(v, x[free]) < bending_of_interpolant(v, x[stiff])
    # lam = 10: the choice has the lower energy at that lam, by both oracles.
    for energy in (energy_closed_form, energy_scipy):
        assert energy(v, x[stiff], LARGE) < energy(v, x[free], LARGE)
    # Nearer affine: its least-squares affine residual (the lam -> infinity limit) is smaller.
    assert energy_closed_form(v, x[stiff], 1e9) < energy_closed_form(v, x[free], 1e9)
