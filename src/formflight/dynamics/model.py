"""The quadcopter plant: nonlinear eqs (1)-(6) and the linear model of eq. (37).

The ``*_row`` functions are compiled and work on one drone; the compiled loop
calls them directly. ``state_derivative`` is the array API over ``(N, 12)``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from formflight._jit import FASTMATH
from formflight.dynamics import layout as L
from formflight.dynamics.params import QuadParams, pack

NONLINEAR, LINEAR = 0, 1
PLANT_KINDS = {"nonlinear": NONLINEAR, "linear": LINEAR}


# Trig row layout: sin and cos of theta, phi, psi.
SIN_TH, COS_TH, SIN_PH, COS_PH, SIN_PS, COS_PS = range(6)
N_TRIG = 6


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def fill_trig(x: np.ndarray, trig: np.ndarray) -> None:
    """Sines and cosines of the attitude of state x into ``trig`` (6,)."""
    trig[SIN_TH] = math.sin(x[L.THETA])
    trig[COS_TH] = math.cos(x[L.THETA])
    trig[SIN_PH] = math.sin(x[L.PHI])
    trig[COS_PH] = math.cos(x[L.PHI])
    trig[SIN_PS] = math.sin(x[L.PSI])
    trig[COS_PS] = math.cos(x[L.PSI])


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def nonlinear_row(p: np.ndarray, x: np.ndarray, u: np.ndarray, f: np.ndarray, out: np.ndarray):
    """Eqs (1), (2), (5), (6) for one drone, plus an external world force.

    Parameters
    ----------
    p : (N_PARAM,) packed ``QuadParams``.
    x : (12,) state of eq. (7).
    u : (4,) applied ``[T, Mx, My, Mz]``.
    f : (3,) external force [N; world, z up] (wind); it enters eq. (1) as
        ``R^T f / m`` with ``R`` the body-to-world rotation of eq. (5).
    out : (12,) the state derivative, written in place.
    """
    trig = np.empty(N_TRIG)
    fill_trig(x, trig)
    nonlinear_trig_row(p, x, trig, u, f, out)


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def nonlinear_trig_row(p, x, trig, u, f, out):
    """``nonlinear_row`` with the attitude's sines and cosines given in ``trig`` (6,).

    The compiled loop gets them cheaply for the RK4 stages (see
    ``simulation.kernel``); they must equal those of x's angles.
    """
    g = p[L.P_G]
    inv_m = p[L.P_INV_MASS]
    jx = p[L.P_JX]
    jy = p[L.P_JY]
    jz = p[L.P_JZ]
    gyro = p[L.P_GYRO]
    vx, vy, vz = x[L.VX], x[L.VY], x[L.VZ]
    wx, wy, wz = x[L.WX], x[L.WY], x[L.WZ]
    thrust, mx, my, mz = u[L.T], u[L.MX], u[L.MY], u[L.MZ]
    sth, cth = trig[SIN_TH], trig[COS_TH]
    sph, cph = trig[SIN_PH], trig[COS_PH]
    sps, cps = trig[SIN_PS], trig[COS_PS]

    # Body-to-world rotation, the coefficients of eq. (5) (z up, body z down).
    r00 = cps * cth
    r01 = -sps * cph + cps * sth * sph
    r02 = sps * sph + cps * sth * cph
    r10 = sps * cth
    r11 = cps * cph + sps * sth * sph
    r12 = -cps * sph + sps * sth * cph
    r20 = sth
    r21 = -cth * sph
    r22 = -cth * cph
    fx, fy, fz = f[0] * inv_m, f[1] * inv_m, f[2] * inv_m
    inv_cth = 1.0 / cth

    # Eq. (1).
    out[L.VX] = -vz * wy + vy * wz - g * sth + r00 * fx + r10 * fy + r20 * fz
    out[L.VY] = -vx * wz + vz * wx + g * cth * sph + r01 * fx + r11 * fy + r21 * fz
    out[L.VZ] = -vy * wx + vx * wy + g * cth * cph - thrust * inv_m + r02 * fx + r12 * fy + r22 * fz
    # Eq. (2), with the gyroscopic term (k_wT / k_MT) J_mp M_z w as printed.
    out[L.WX] = (-wy * wz * (jz - jy) + mx - gyro * mz * wy) * p[L.P_INV_JX]
    out[L.WY] = (-wx * wz * (jx - jz) + my - gyro * mz * wx) * p[L.P_INV_JY]
    out[L.WZ] = mz * p[L.P_INV_JZ]
    # Eq. (6).
    out[L.THETA] = wy * cph - wz * sph
    out[L.PHI] = wx + (wy * sph + wz * cph) * (sth * inv_cth)
    out[L.PSI] = (wy * sph + wz * cph) * inv_cth
    # Eq. (5).
    out[L.X] = r00 * vx + r01 * vy + r02 * vz
    out[L.Y] = r10 * vx + r11 * vy + r12 * vz
    out[L.Z] = r20 * vx + r21 * vy + r22 * vz


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def linear_row(p: np.ndarray, x: np.ndarray, u: np.ndarray, f: np.ndarray, out: np.ndarray):
    """Eq. (37) for one drone: the model linearised at hover, same arguments as ``nonlinear_row``.

    The thrust enters as its deviation from hover, ``T - m g`` (eq. 15), and
    the world force through the hover rotation ``diag(1, 1, -1)``.
    """
    g = p[L.P_G]
    inv_m = p[L.P_INV_MASS]
    out[L.VX] = -g * x[L.THETA] + f[0] * inv_m
    out[L.VY] = g * x[L.PHI] + f[1] * inv_m
    out[L.VZ] = -(u[L.T] - p[L.P_MASS] * g) * inv_m - f[2] * inv_m
    out[L.WX] = u[L.MX] * p[L.P_INV_JX]
    out[L.WY] = u[L.MY] * p[L.P_INV_JY]
    out[L.WZ] = u[L.MZ] * p[L.P_INV_JZ]
    out[L.THETA] = x[L.WY]
    out[L.PHI] = x[L.WX]
    out[L.PSI] = x[L.WZ]
    out[L.X] = x[L.VX]
    out[L.Y] = x[L.VY]
    out[L.Z] = -x[L.VZ]


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def linear_trig_row(p, x, trig, u, f, out):
    """``linear_row`` with the signature of ``nonlinear_trig_row``; eq. (37) needs no trig."""
    linear_row(p, x, u, f, out)


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def plant_row(kind: int, p: np.ndarray, x: np.ndarray, u: np.ndarray, f: np.ndarray, out):
    """Dispatch to the nonlinear (``NONLINEAR``) or linear (``LINEAR``) plant."""
    if kind == LINEAR:
        linear_row(p, x, u, f, out)
    else:
        nonlinear_row(p, x, u, f, out)


@nb.njit(cache=True)
def _derivative_all(kind, prm, state, inputs, force, out):
    for i in range(state.shape[0]):
        plant_row(kind, prm[i], state[i], inputs[i], force[i], out[i])


def state_derivative(
    params: QuadParams | list[QuadParams],
    state: np.ndarray,
    inputs: np.ndarray,
    force: np.ndarray | None = None,
    plant: str = "nonlinear",
) -> np.ndarray:
    """Time derivative of the state, eqs (1)-(6) (or eq. 37 with ``plant="linear"``).

    Parameters
    ----------
    params : QuadParams or list of QuadParams
        One set for all drones or one per drone.
    state : ndarray, shape (N, 12) or (12,)
        State of eq. (7).
    inputs : ndarray, shape (N, 4) or (4,)
        ``[T, Mx, My, Mz]`` [N, N m].
    force : ndarray, shape (N, 3), optional
        External force [N; world, z up]. Default zero.
    plant : {"nonlinear", "linear"}

    Returns
    -------
    ndarray, same shape as ``state``
        dx/dt in the units of the state per second.
    """
    single = np.ndim(state) == 1
    x = np.atleast_2d(np.asarray(state, dtype=float))
    u = np.atleast_2d(np.asarray(inputs, dtype=float))
    n = x.shape[0]
    f = np.zeros((n, 3)) if force is None else np.atleast_2d(np.asarray(force, dtype=float))
    out = np.empty_like(x)
    _derivative_all(PLANT_KINDS[plant], pack(params, n), x, u, f, out)
    return out[0] if single else out


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def fill_rotation(x: np.ndarray, r: np.ndarray) -> None:
    """Body-to-world rotation of eq. (5) at state x into ``r`` (3, 3) (z up, body z down)."""
    sth, cth = math.sin(x[L.THETA]), math.cos(x[L.THETA])
    sph, cph = math.sin(x[L.PHI]), math.cos(x[L.PHI])
    sps, cps = math.sin(x[L.PSI]), math.cos(x[L.PSI])
    r[0, 0] = cps * cth
    r[0, 1] = -sps * cph + cps * sth * sph
    r[0, 2] = sps * sph + cps * sth * cph
    r[1, 0] = sps * cth
    r[1, 1] = cps * cph + sps * sth * sph
    r[1, 2] = -cps * sph + sps * sth * cph
    r[2, 0] = sth
    r[2, 1] = -cth * sph
    r[2, 2] = -cth * cph


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def world_velocity(x: np.ndarray, r: np.ndarray, out: np.ndarray) -> None:
    """World velocity (eq. 5) of state x into ``out`` (3,); ``r`` (3, 3) is scratch."""
    fill_rotation(x, r)
    for a in range(3):
        out[a] = r[a, 0] * x[L.VX] + r[a, 1] * x[L.VY] + r[a, 2] * x[L.VZ]


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def set_world_velocity(x: np.ndarray, v: np.ndarray, r: np.ndarray) -> None:
    """Set x's body velocities so that its world velocity (eq. 5) is ``v`` (3,)."""
    fill_rotation(x, r)
    for b in range(3):
        x[L.VX + b] = r[0, b] * v[0] + r[1, b] * v[1] + r[2, b] * v[2]
