"""LQR with integral action on the position error, eqs (40)-(44).

Design (``design_lqr_integral``) is separate from the law (``lqr_row``).

The thesis prints the cost of eq. (40) on the derivatives of the augmented
state and the input, ``J = int(xa_dot' Q xa_dot + u_dot' R u_dot) dt``. We read
it, as the rest of section 3.2.1 and Fig. 7 do, as the standard LQR cost on
the augmented state and the input deviation,

.. math:: J = \\int_0^\\infty (x_a^T Q x_a + u^T R u)\\, dt,
          \\qquad x_a = [\\textstyle\\int e\\, d\\tau,\\; x - \\hat x],

with ``e = r - y_p`` (eqs 41-43). The law is eq. (44),

.. math:: u = u_0 + K_i \\int e\\, d\\tau - K_p (x - \\hat x),

where ``u0 = [m g, 0, 0, 0]`` is the hover input of eq. (15) and ``x_hat``
holds the position and yaw setpoints (all other state setpoints are zero).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba as nb
import numpy as np
import scipy.linalg as sla

from formflight._jit import FASTMATH
from formflight.control.base import LQR
from formflight.dynamics import layout as L
from formflight.dynamics.linear import linearize, position_output
from formflight.dynamics.params import QuadParams

N_INTEGRAL = 3
# Packed gain vector: u0 (4), Kp (4x12), Ki (4x3), integral limit (1).
_U0 = 0
_KP = _U0 + L.N_INPUT
_KI = _KP + L.N_INPUT * L.N_STATE
_ILIM = _KI + L.N_INPUT * N_INTEGRAL
_N_GAINS = _ILIM + 1


def augmented_model(params: QuadParams) -> tuple[np.ndarray, np.ndarray]:
    """The continuous augmented system of eq. (41): state ``[int e (3), x (12)]``.

    ``d/dt int e = r - C_p x`` with r held constant, so in deviation form
    ``A_a = [[0, -C_p], [0, A]]`` and ``B_a = [[0], [B]]``; shapes (15, 15), (15, 4).
    """
    a, b = linearize(params)
    c = position_output()
    n = N_INTEGRAL + L.N_STATE
    a_aug = np.zeros((n, n))
    a_aug[:N_INTEGRAL, N_INTEGRAL:] = -c
    a_aug[N_INTEGRAL:, N_INTEGRAL:] = a
    b_aug = np.zeros((n, L.N_INPUT))
    b_aug[N_INTEGRAL:, :] = b
    return a_aug, b_aug


def sampled_augmented_model(params: QuadParams, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The augmented system sampled at ``dt`` [s] as the compiled loop runs it.

    The plant part is the exact zero-order-hold discretisation of (A, B); the
    integrator is the forward-Euler sum the law applies,
    ``xi[k+1] = xi[k] + dt (r - C_p x[k])``.
    """
    a, b = linearize(params)
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = a * dt
    block[:n, n:] = b * dt
    phi = sla.expm(block)
    ad, bd = phi[:n, :n], phi[:n, n:]
    na = N_INTEGRAL + n
    a_aug = np.eye(na)
    a_aug[:N_INTEGRAL, N_INTEGRAL:] = -dt * position_output()
    a_aug[N_INTEGRAL:, N_INTEGRAL:] = ad
    b_aug = np.zeros((na, m))
    b_aug[N_INTEGRAL:, :] = bd
    return a_aug, b_aug


@dataclass(frozen=True)
class LQRIntegralGains:
    """Gains of the LQR-I law, eq. (44).

    Attributes
    ----------
    kp : ndarray (4, 12)
        State feedback gain K_p [input units per state unit].
    ki : ndarray (4, 3)
        Integral gain K_i on the position error integral [N/(m s), N m/(m s)].
    u0 : ndarray (4,)
        Hover input ``[m g, 0, 0, 0]`` of the controller's model [N, N m].
    dt : float or None
        Sampling period the gains were designed for [s]; None for a
        continuous-time design.
    integral_limit : float
        Anti-windup clamp on each integrator state [m s].
    """

    kp: np.ndarray
    ki: np.ndarray
    u0: np.ndarray
    dt: float | None
    integral_limit: float
    kind: int = field(default=LQR, init=False)
    name: str = field(default="lqr", init=False)
    memory_size: int = field(default=N_INTEGRAL, init=False)

    def packed(self) -> np.ndarray:
        """The flat gain vector the compiled law reads."""
        g = np.empty(_N_GAINS)
        g[_U0:_KP] = self.u0
        g[_KP:_KI] = self.kp.ravel()
        g[_KI:_ILIM] = self.ki.ravel()
        g[_ILIM] = self.integral_limit
        return g

    def initial_memory(self, n: int) -> np.ndarray:
        """Zeroed integrator states ``(n, 3)`` [m s]."""
        return np.zeros((n, N_INTEGRAL))


def design_lqr_integral(
    params: QuadParams,
    q: np.ndarray,
    r: np.ndarray,
    dt: float | None = None,
    integral_limit: float = 5.0,
) -> LQRIntegralGains:
    """Design the LQR-I gains from the linear model, eqs (37) and (40)-(44).

    Parameters
    ----------
    params : QuadParams
        The controller's model of the vehicle.
    q : ndarray, shape (15, 15) or (15,)
        State weight on ``[int e_x, int e_y, int e_z, x (12 of eq. 7)]``,
        positive semi-definite (a vector is the diagonal).
    r : ndarray, shape (4, 4) or (4,)
        Input weight on ``[T, Mx, My, Mz]``, positive definite.
    dt : float, optional
        Controller period [s]. Given, the design is the discrete LQR of the
        zero-order-hold sampled system (``sampled_augmented_model``), stable at
        that rate by construction; None designs the continuous LQR.
    integral_limit : float
        Anti-windup clamp on each integrator state [m s].
    """
    q = np.diag(q) if np.ndim(q) == 1 else np.asarray(q, dtype=float)
    r = np.diag(r) if np.ndim(r) == 1 else np.asarray(r, dtype=float)
    if dt is None:
        a, b = augmented_model(params)
        p = sla.solve_continuous_are(a, b, q, r)
        k = np.linalg.solve(r, b.T @ p)
    else:
        a, b = sampled_augmented_model(params, dt)
        p = sla.solve_discrete_are(a, b, q, r)
        k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
    u0 = np.array([params.hover_thrust, 0.0, 0.0, 0.0])
    return LQRIntegralGains(
        kp=k[:, N_INTEGRAL:].copy(),
        ki=-k[:, :N_INTEGRAL].copy(),
        u0=u0,
        dt=dt,
        integral_limit=integral_limit,
    )


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def wrap_angle(a: float) -> float:
    """An angle difference wrapped to [-pi, pi) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def _position_error(x, sp, c):
    """Component c of e = r - y_p, eq. (42) [m]."""
    return sp[L.SP_X + c] - x[L.X + c]


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def lqr_row(gains, x, sp, mem, saturated, dt, u):
    """Eq. (44) for one drone; updates the integrator ``mem`` (3,) in place.

    The input at step k uses the integrator of step k; the integrator then adds
    ``dt e[k]`` (forward Euler, as designed). Anti-windup: while the previous
    allocation saturated a rotor, an integrator does not grow further in the
    direction it already points (conditional integration), and each is
    clamped to the integral limit.
    """
    for j in range(L.N_INPUT):
        acc = gains[_U0 + j]
        for c in range(N_INTEGRAL):
            acc += gains[_KI + j * N_INTEGRAL + c] * mem[c]
        row = _KP + j * L.N_STATE
        for s in range(L.X):
            dev = wrap_angle(x[s] - sp[L.SP_YAW]) if s == L.PSI else x[s]
            acc -= gains[row + s] * dev
        for c in range(3):
            acc += gains[row + L.X + c] * _position_error(x, sp, c)
        u[j] = acc
    lim = gains[_ILIM]
    for c in range(N_INTEGRAL):
        e = _position_error(x, sp, c)
        if saturated and mem[c] * e > 0.0:
            continue
        mem[c] = min(max(mem[c] + dt * e, -lim), lim)
