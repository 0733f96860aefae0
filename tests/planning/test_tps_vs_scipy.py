"""The TPS fit of eq. (39) against scipy's ``RBFInterpolator`` as the oracle.

``fit_tps`` solves ``[[K + lam I, P], [P^T, 0]] [w; a] = [y; 0]`` with ``P = [1, v]``.
``scipy.interpolate.RBFInterpolator(v, y, kernel=..., smoothing=s, degree=1)``
solves the same system: it adds ``s`` to the kernel matrix's diagonal and appends
the degree-1 polynomial with the side condition ``P^T w = 0``. (It shifts and
scales the coordinates of the polynomial part only, which spans the same affine
functions.) The kernels are the same functions of the distance: our 2D
``U(r) = r^2 log r`` is scipy's ``"thin_plate_spline"``, our 3D ``U(r) = -r`` is
scipy's ``"linear"``; with the default ``epsilon = 1`` neither is rescaled. So
on coordinates in metres ``lam`` *is* ``smoothing``.

``match_tps`` fits on coordinates divided by a length ``L`` (the slots' RMS
radius), so its dimensionless ``lam`` is a different smoothing in metres. With
``v' = v / L`` the kernel becomes ``U(r / L) = U(r) / L^2 - r^2 log(L) / L^2``
in 2D, whose second term ``sum_j w_j |v_i - v_j|^2`` is an affine function of
``v_i`` when ``P^T w = 0`` (absorbed by the polynomial), and ``U(r) / L`` in 3D.
Multiplying the scaled system through by ``L^2`` (2D) or ``L`` (3D): the same map
is scipy's fit in metres with ``smoothing = lam L^2`` (2D) or ``lam L`` (3D).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import RBFInterpolator

from formflight.planning.tps import fit_tps, fit_tps_reduced

SCIPY_KERNEL = {2: "thin_plate_spline", 3: "linear"}
LAMS = (0.0, 1e-3, 0.1, 1.0, 10.0)
# Both solve the same dense (k + d + 1) system in float64 by LU, so they differ only
# by rounding: on these sets by at most 6e-14 of the map's scale, well inside 1e-11.
RTOL = 1e-11


def random_problem(d: int, k: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """k control points in a 10 m box, a bent target map of them, 200 query points."""
    rng = np.random.default_rng(seed)
    v = rng.uniform(-5.0, 5.0, (k, d))
    y = v @ rng.normal(size=(d, d)) + np.sin(v[:, ::-1]) + rng.normal(0.0, 0.3, (k, d))
    q = rng.uniform(-6.0, 6.0, (200, d))  # inside and a little outside the hull
    return v, y, q


def close(ours: np.ndarray, oracle: np.ndarray) -> None:
    np.testing.assert_allclose(ours, oracle, rtol=0, atol=RTOL * np.abs(oracle).max())


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("lam", LAMS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fit_tps_is_scipys_rbf_fit_with_smoothing_lam(d: int, lam: float, seed: int) -> None:
    v, y, q = random_problem(d, 40, seed)
    oracle = RBFInterpolator(v, y, kernel=SCIPY_KERNEL[d], smoothing=lam, degree=1)
    warp = fit_tps(v, y, lam=lam)
    close(warp(q), oracle(q))
    close(warp(v), oracle(v))


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("lam", [1e-3, 1.0])
def test_the_reduced_fit_on_every_control_point_is_scipys_fit(d: int, lam: float) -> None:
    """With all drones as centres (n <= 150 in match_tps) the least-squares fit is fit_tps."""
    v, y, q = random_problem(d, 60, 3)
    oracle = RBFInterpolator(v, y, kernel=SCIPY_KERNEL[d], smoothing=lam, degree=1)
    close(fit_tps_reduced(v, y, v, lam=lam)(q), oracle(q))


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("lam", [0.01, 1.0, 10.0])
def test_lam_in_scaled_units_is_smoothing_lam_times_the_scale_to_the_kernel_degree(
    d: int, lam: float
) -> None:
    """match_tps's dimensionless lam on coordinates / L is smoothing lam L^2 (2D), lam L (3D)."""
    v, y, q = random_problem(d, 40, 4)
    scale = 3.7  # m, any length: match_tps uses the slots' RMS radius
    scaled = fit_tps(v / scale, y / scale, lam=lam)
    smoothing = lam * scale ** (2 if d == 2 else 1)
    oracle = RBFInterpolator(v, y, kernel=SCIPY_KERNEL[d], smoothing=smoothing, degree=1)
    close(scale * scaled(q / scale), oracle(q))
    # The mapping is not the identity: the unscaled smoothing gives another map.
    other = RBFInterpolator(v, y, kernel=SCIPY_KERNEL[d], smoothing=lam, degree=1)
    assert np.abs(other(q) - oracle(q)).max() > 1e3 * RTOL * np.abs(oracle(q)).max()
