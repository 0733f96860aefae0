"""The analytic linear model at hover, eqs (30) and (35)."""

from __future__ import annotations

import numpy as np

from formflight.dynamics import layout as L
from formflight.dynamics.params import QuadParams


def linearize(params: QuadParams) -> tuple[np.ndarray, np.ndarray]:
    """The matrices A ``(12, 12)`` of eq. (30) and B ``(12, 4)`` of eq. (35).

    Linearisation of eqs (1)-(6) at hover, ``x0 = 0`` and ``u0 = [m g, 0, 0, 0]``
    (eq. 15), so ``dx/dt = A x + B (u - u0)``.
    """
    a = np.zeros((L.N_STATE, L.N_STATE))
    a[L.VX, L.THETA] = -params.g
    a[L.VY, L.PHI] = params.g
    a[L.THETA, L.WY] = 1.0
    a[L.PHI, L.WX] = 1.0
    a[L.PSI, L.WZ] = 1.0
    a[L.X, L.VX] = 1.0
    a[L.Y, L.VY] = 1.0
    a[L.Z, L.VZ] = -1.0
    b = np.zeros((L.N_STATE, L.N_INPUT))
    b[L.VZ, L.T] = -1.0 / params.mass
    b[L.WX, L.MX] = 1.0 / params.jx
    b[L.WY, L.MY] = 1.0 / params.jy
    b[L.WZ, L.MZ] = 1.0 / params.jz
    return a, b


def position_output() -> np.ndarray:
    """C_p ``(3, 12)`` that picks the performance outputs y_p = [x, y, z] of eq. (14)."""
    c = np.zeros((3, L.N_STATE))
    c[0, L.X] = c[1, L.Y] = c[2, L.Z] = 1.0
    return c
