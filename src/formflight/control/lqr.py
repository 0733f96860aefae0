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

Which error the integrator sums is a choice (``integral_error``):

- ``"setpoint"``: ``e = r - y_p`` of eq. (42), as printed. After a setpoint
  step the integrator fills up during the transient and must then unwind,
  which costs overshoot and a slow tail unless its weight is tiny, and a tiny
  weight rejects mass mismatch and wind only slowly.
- ``"reference_model"`` (formflight's default, our addition): ``e = r_m - y_p``
  where ``r_m`` is the position of the nominal closed loop without the
  integrator, ``x_m[k+1] = A_d x_m[k] - B_d K_p (x_m[k] - x_hat)``, run inside
  the controller from the drone's initial state. On the nominal plant the
  drone follows ``r_m`` and the integrator stays near zero, so steps do not
  wind it up; under mismatch or wind the drone leaves ``r_m`` and the
  integrator acts with its full LQR gain. In steady state ``r_m = r``, so
  the two errors, and eq. (44), agree.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numba as nb
import numpy as np
import scipy.linalg as sla

from formflight._jit import FASTMATH
from formflight.control.base import LQR
from formflight.dynamics import layout as L
from formflight.dynamics.linear import linearize, position_output
from formflight.dynamics.params import QuadParams
from formflight.errors import ControllerDesignError, InvalidArgumentError

N_INTEGRAL = 3
INTEGRAL_ERRORS = ("reference_model", "setpoint")
# Packed gain vector: u0 (4), Kp (4x12), Ki (4x3), integral limit (1), mode (1),
# then the reference model x_m <- [A_d - B_d K_p | B_d K_p S] [x_m; x, y, z, yaw]
# (S picks the setpoint states) as a count and (row, column, value) triplets
# of its entries that are not zero: the model's channels barely couple, so
# about 50 of its 192 entries matter.
_U0 = 0
_KP = _U0 + L.N_INPUT
_KI = _KP + L.N_INPUT * L.N_STATE
_ILIM = _KI + L.N_INPUT * N_INTEGRAL
_MODE = _ILIM + 1
_NNZ = _MODE + 1
_TRIPLETS = _NNZ + 1
_SETPOINT_STATES = (L.X, L.Y, L.Z, L.PSI)  # the state each setpoint entry sets
# Entries this much smaller than the largest are round-off of the Riccati solution.
_MODEL_ZERO = 1e-12
# Memory: integrator (3), then the reference model state (12).
_M_MODEL = N_INTEGRAL
MEMORY_SIZE = N_INTEGRAL + L.N_STATE
# The augmented state's entries, for messages about a closed-loop mode.
AUGMENTED_NAMES = ("int e_x", "int e_y", "int e_z", *L.STATE_NAMES)
# The stability margin. The closed loop's eigenvalues are the stable halves of
# the Riccati pencil's pairs, (z, 1/conj(z)) sampled and (s, -conj(s))
# continuous. A pair 2 d apart acts as a double eigenvalue under round-off,
# which moves one by about sqrt(eps) (relative to the pencil's scale, 1 for a
# sampled loop): a mode within sqrt(eps) of the unit circle (the imaginary
# axis) is one the solver cannot tell from its unstable partner, so neither
# its decay nor the gains that set it can be trusted. It also keeps out the
# mode on the circle that a state no weight sees leaves (eigenvalue 1,
# returned as 1 +- 1e-15). At 200 Hz it admits time constants up to 3.4e5 s.
STABILITY_MARGIN = math.sqrt(float(np.finfo(float).eps))
# Weights further apart than this lose the small ones to round-off in the
# Riccati solvers (measured: a spread of 1e13 gave a 90-hour mode, 1e17 no
# solution); named in a refusal as the likely cause.
_WEIGHT_SPREAD = 1e12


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
    ad, bd = zoh(*linearize(params), dt)
    n, m = bd.shape
    na = N_INTEGRAL + n
    a_aug = np.eye(na)
    a_aug[:N_INTEGRAL, N_INTEGRAL:] = -dt * position_output()
    a_aug[N_INTEGRAL:, N_INTEGRAL:] = ad
    b_aug = np.zeros((na, m))
    b_aug[N_INTEGRAL:, :] = bd
    return a_aug, b_aug


def zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of (A, B) at period ``dt`` [s]."""
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = a * dt
    block[:n, n:] = b * dt
    phi = sla.expm(block)
    return phi[:n, :n], phi[:n, n:]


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
    integral_error : {"reference_model", "setpoint"}
        What the integrator sums (see the module docstring).
    model_a, model_bk : ndarray (12, 12)
        The reference model's ``A_d`` and ``B_d K_p`` at the controller period
        (zero when no reference model is in use).
    """

    kp: np.ndarray
    ki: np.ndarray
    u0: np.ndarray
    dt: float | None
    integral_limit: float
    integral_error: str
    model_a: np.ndarray
    model_bk: np.ndarray
    kind: int = field(default=LQR, init=False)
    name: str = field(default="lqr", init=False)
    memory_size: int = field(default=MEMORY_SIZE, init=False)

    def packed(self) -> np.ndarray:
        """The flat gain vector the compiled law reads."""
        model = np.hstack([self.model_a - self.model_bk, self.model_bk[:, list(_SETPOINT_STATES)]])
        rows, cols = np.nonzero(np.abs(model) > _MODEL_ZERO * max(np.abs(model).max(), 1e-300))
        g = np.empty(_TRIPLETS + 3 * rows.size)
        g[_U0:_KP] = self.u0
        g[_KP:_KI] = self.kp.ravel()
        g[_KI:_ILIM] = self.ki.ravel()
        g[_ILIM] = self.integral_limit
        g[_MODE] = INTEGRAL_ERRORS.index(self.integral_error)
        g[_NNZ] = rows.size
        g[_TRIPLETS + 0 :: 3] = rows
        g[_TRIPLETS + 1 :: 3] = cols
        g[_TRIPLETS + 2 :: 3] = model[rows, cols]
        return g

    def initial_memory(self, state: np.ndarray) -> np.ndarray:
        """Memory ``(N, 15)`` for drones starting at ``state`` (N, 12).

        The integrators start at zero [m s]; the reference model starts at
        the drone's own state.
        """
        state = np.atleast_2d(state)
        mem = np.zeros((state.shape[0], MEMORY_SIZE))
        mem[:, _M_MODEL:] = state
        return mem


def design_lqr_integral(
    params: QuadParams,
    q: np.ndarray,
    r: np.ndarray,
    dt: float | None = None,
    integral_limit: float = 20.0,
    integral_error: str = "reference_model",
    model_dt: float | None = None,
    weight_names: Sequence[str] | None = None,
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
    integral_error : {"reference_model", "setpoint"}
        What the integrator sums (see the module docstring); ``"setpoint"``
        is eq. (42) as printed. The defaults of this and ``integral_limit``
        are ``[controller.lqr]``'s (the schema reads them from here).
    model_dt : float, optional
        Period at which the law runs [s], for the reference model and the
        stability check; default ``dt``. Required for a continuous design
        with the reference model.
    weight_names : sequence of 19 str, optional
        Names of q's 15 diagonal entries, then r's 4, in error messages;
        default ``q[0]`` ... ``q[14]``, ``r[0]`` ... ``r[3]``.

    Raises
    ------
    ControllerDesignError
        The Riccati equation has no stabilising solution, the gains are not
        finite, or the closed loop is not stable at the period the law runs
        at (``model_dt``, else ``dt``; a continuous design with neither is
        checked in continuous time). See ``check_closed_loop``.
    """
    if integral_error not in INTEGRAL_ERRORS:
        raise InvalidArgumentError(
            f"integral_error must be one of {INTEGRAL_ERRORS}, got {integral_error!r}"
        )
    model_dt = dt if model_dt is None else model_dt
    if model_dt is None and integral_error == "reference_model":
        raise InvalidArgumentError("a continuous design needs model_dt, the period the law runs at")
    q, r, names = _weights(q, r, weight_names)
    try:
        # Round-off and overflow inside the solvers end in an exception or in
        # non-finite gains, both turned into one refusal below.
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            if dt is None:
                a, b = augmented_model(params)
                p = sla.solve_continuous_are(a, b, q, r)
                k = np.linalg.solve(r, b.T @ p)
            else:
                a, b = sampled_augmented_model(params, dt)
                p = sla.solve_discrete_are(a, b, q, r)
                k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
    except ValueError as exc:  # numpy's LinAlgError is a ValueError
        reason = " ".join(str(exc).split())
        raise ControllerDesignError(
            "the Riccati equation has no stabilising solution for these weights "
            f"({_weight_hint(q, r, names, zeros=True)}the solver says: {reason})"
        ) from None
    if not np.all(np.isfinite(k)):
        raise ControllerDesignError(
            f"the gains are not finite ({_weight_hint(q, r, names, zeros=True)}"
            "the Riccati solution overflowed)"
        )
    u0 = np.array([params.hover_thrust, 0.0, 0.0, 0.0])
    kp = k[:, N_INTEGRAL:].copy()
    if model_dt is None:  # no reference model in use: zero matrices keep the layout
        ad, bd = np.zeros((L.N_STATE, L.N_STATE)), np.zeros((L.N_STATE, L.N_INPUT))
    else:
        ad, bd = zoh(*linearize(params), model_dt)
    gains = LQRIntegralGains(
        kp=kp,
        ki=-k[:, :N_INTEGRAL].copy(),
        u0=u0,
        dt=dt,
        integral_limit=integral_limit,
        integral_error=integral_error,
        model_a=ad,
        model_bk=bd @ kp,
    )
    check_closed_loop(params, gains, model_dt, q, r, names)
    return gains


def gain_matrix(gains: LQRIntegralGains) -> np.ndarray:
    """The gain ``K`` (4, 15) on the augmented state: eq. (44) is ``u = u0 - K x_a``.

    ``x_a = [int e (3), x - x_hat (12)]``, so ``K = [-K_i, K_p]``.
    """
    return np.hstack([-gains.ki, gains.kp])


def sampled_closed_loop(params: QuadParams, gains: LQRIntegralGains, dt: float) -> np.ndarray:
    """The LQR-I loop on the linear model sampled at ``dt`` [s]: ``A_a - B_a K``, (15, 15).

    ``x_a[k+1] = (A_a - B_a K) x_a[k]`` with ``(A_a, B_a)`` of
    ``sampled_augmented_model`` (the plant held over each period, the
    integrator summed as the law sums it) and ``K`` of ``gain_matrix``.
    """
    a, b = sampled_augmented_model(params, dt)
    return a - b @ gain_matrix(gains)


def check_closed_loop(
    params: QuadParams,
    gains: LQRIntegralGains,
    dt: float | None,
    q: np.ndarray | None = None,
    r: np.ndarray | None = None,
    weight_names: Sequence[str] | None = None,
) -> None:
    """Refuse LQR-I gains whose closed loop does not decay at the period the law runs at.

    The loop is ``sampled_closed_loop(params, gains, dt)``; its spectral
    radius must be below ``1 - STABILITY_MARGIN`` (about ``1 - 1.5e-8``,
    see the comment at ``STABILITY_MARGIN``). With the reference model in
    use its own loop, ``A_d - B_d K_p``, runs inside the controller and must
    pass the same test. With ``dt`` None the continuous loop ``A_a - B_a K``
    of eq. (41) must have every real part below ``-STABILITY_MARGIN *
    max(1, |s|_max)`` [1/s].

    Parameters
    ----------
    params : QuadParams
        The controller's model of the vehicle.
    gains : LQRIntegralGains
    dt : float or None
        Period the law runs at [s]; None checks the continuous loop.
    q, r : ndarray, optional
        The weights, (15, 15) and (4, 4), only to name the likely cause.
    weight_names : sequence of 19 str, optional
        As in ``design_lqr_integral``.

    Raises
    ------
    ControllerDesignError
        A mode that does not decay, named by the state it moves most.
    """
    if dt is None:
        a, b = augmented_model(params)
        loops = [("the continuous closed loop", a - b @ gain_matrix(gains), 0)]
    else:
        loops = [
            (f"the closed loop sampled at {dt:g} s", sampled_closed_loop(params, gains, dt), 0)
        ]
        if gains.integral_error == "reference_model":
            loops.append(
                (
                    f"the reference model (the loop without its integrator) at {dt:g} s",
                    gains.model_a - gains.model_bk,
                    N_INTEGRAL,
                )
            )
    for what, a_cl, offset in loops:
        values, vectors = np.linalg.eig(a_cl)
        if dt is None:
            tol = STABILITY_MARGIN * max(1.0, float(np.abs(values).max()))
            worst = int(np.argmax(values.real))
            bad = not values[worst].real < -tol
            size = f"a mode with real part {values[worst].real:.3g}/s, not below -{tol:.1e}/s"
        else:
            tol = STABILITY_MARGIN
            worst = int(np.argmax(np.abs(values)))
            bad = not np.abs(values[worst]) < 1.0 - tol
            radius = _radius(float(np.abs(values[worst])))
            size = f"a mode with |z| = {radius}, not below 1 - {tol:.1e}"
        if not bad:
            continue
        names = _names(weight_names)
        entry = offset + int(np.argmax(np.abs(vectors[:, worst])))
        where = f"mostly {AUGMENTED_NAMES[entry]}"
        if q is not None:
            where += f", {names[entry]} = {q[entry, entry]:g}"
        hint = "" if q is None or r is None else _weight_hint(q, r, names, zeros=False)
        raise ControllerDesignError(
            f"{what} is not stable: {size} ({where}){'; ' + hint.rstrip('; ') if hint else ''}"
        )


def _radius(rho: float) -> str:
    """A spectral radius for a message: ``1 - 2.8e-13`` where ``0.9999999`` would hide it."""
    return f"1 - {1.0 - rho:.1e}" if 0.0 < 1.0 - rho < 1e-4 else f"{rho:.6g}"


def _names(weight_names: Sequence[str] | None) -> tuple[str, ...]:
    n = N_INTEGRAL + L.N_STATE
    if weight_names is None:
        return (*(f"q[{i}]" for i in range(n)), *(f"r[{j}]" for j in range(L.N_INPUT)))
    if len(weight_names) != n + L.N_INPUT:
        raise InvalidArgumentError(
            f"weight_names must name {n + L.N_INPUT} weights, got {len(weight_names)}"
        )
    return tuple(weight_names)


def _weights(
    q: np.ndarray, r: np.ndarray, weight_names: Sequence[str] | None
) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """Q (15, 15) and R (4, 4) from vectors or matrices, refusing entries out of range."""
    n = N_INTEGRAL + L.N_STATE
    names = _names(weight_names)
    q = np.diag(np.asarray(q, dtype=float)) if np.ndim(q) == 1 else np.asarray(q, dtype=float)
    r = np.diag(np.asarray(r, dtype=float)) if np.ndim(r) == 1 else np.asarray(r, dtype=float)
    if q.shape != (n, n) or r.shape != (L.N_INPUT, L.N_INPUT):
        raise InvalidArgumentError(
            f"q must be ({n},) or ({n}, {n}) and r (4,) or (4, 4), got {q.shape}, {r.shape}"
        )
    for m, first, lowest in ((q, 0, "non-negative"), (r, n, "positive")):
        d = np.diag(m)
        for i in range(d.size):
            if not np.isfinite(d[i]) or d[i] < 0 or (lowest == "positive" and d[i] == 0):
                raise ControllerDesignError(
                    f"{names[first + i]} = {d[i]:g}: must be {lowest} and finite"
                )
        if not np.all(np.isfinite(m)):
            raise ControllerDesignError(f"{names[first].split('[')[0]}: has non-finite entries")
    return q, r, names


def _weight_hint(q: np.ndarray, r: np.ndarray, names: Sequence[str], zeros: bool) -> str:
    """What in the weights likely makes a design fail, ending in ``"; "``, or ``""``."""
    w = np.concatenate([np.diag(q), np.diag(r)])
    hints = []
    positive = np.flatnonzero(w > 0)
    big, small = int(positive[np.argmax(w[positive])]), int(positive[np.argmin(w[positive])])
    with np.errstate(over="ignore"):
        spread = w[big] / w[small]
    if not spread <= _WEIGHT_SPREAD:
        times = f"{spread:.1e}" if np.isfinite(spread) else "over 1e308"
        hints.append(
            f"{names[big]} = {w[big]:g} is {times} times {names[small]} = {w[small]:g}; "
            f"keep the weights within about {_WEIGHT_SPREAD:.0e} of each other"
        )
    zero = [names[int(i)] for i in np.flatnonzero(w == 0)]
    if zeros and zero:
        hints.append(
            f"zero weights: {', '.join(zero)}; a mode that no weight sees must decay on its own"
        )
    return "".join(h + "; " for h in hints)


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def wrap_angle(a: float) -> float:
    """An angle difference wrapped to [-pi, pi) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def _deviation(x, sp, s):
    """Component s < L.X of x - x_hat: the rates, attitude and velocities, whose
    setpoint is zero, but yaw (wrapped). The caller forms the position part."""
    if s == L.PSI:
        return wrap_angle(x[s] - sp[L.SP_YAW])
    return x[s]


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def lqr_row(gains, x, sp, mem, saturated, dt, u):
    """Eq. (44) for one drone; updates the memory ``mem`` (15,) in place.

    The gains come from the model linearised at zero yaw, where body and
    world x-y axes coincide. At yaw psi the model is the same with the
    horizontal position axes turned by psi, so the horizontal position
    deviation and integrator are turned into the heading frame first; at
    psi = 0 this is eq. (44) exactly.

    The input at step k uses the integrator of step k; the integrator then adds
    ``dt e[k]`` (forward Euler, as designed), with e from the setpoint or from
    the reference model (see the module docstring), and the reference model
    takes its own step. Anti-windup: while the previous allocation saturated a
    rotor, an integrator does not grow further in the direction it already
    points (conditional integration), and each is clamped to the integral limit.
    """
    c = math.cos(x[L.PSI])
    s_ = math.sin(x[L.PSI])
    dx = x[L.X] - sp[L.SP_X]
    dy = x[L.Y] - sp[L.SP_Y]
    hx = c * dx + s_ * dy
    hy = -s_ * dx + c * dy
    ix = c * mem[0] + s_ * mem[1]
    iy = -s_ * mem[0] + c * mem[1]
    for j in range(L.N_INPUT):
        row = _KP + j * L.N_STATE
        ki = _KI + j * N_INTEGRAL
        acc = gains[_U0 + j] + gains[ki] * ix + gains[ki + 1] * iy + gains[ki + 2] * mem[2]
        for s in range(L.X):
            acc -= gains[row + s] * _deviation(x, sp, s)
        acc -= gains[row + L.X] * hx + gains[row + L.Y] * hy
        acc -= gains[row + L.Z] * (x[L.Z] - sp[L.SP_Z])
        u[j] = acc
    use_model = gains[_MODE] == 0.0
    lim = gains[_ILIM]
    for k in range(N_INTEGRAL):
        if use_model:
            e = mem[_M_MODEL + L.X + k] - x[L.X + k]
        else:
            e = sp[L.SP_X + k] - x[L.X + k]
        if saturated and mem[k] * e > 0.0:
            continue
        mem[k] = min(max(mem[k] + dt * e, -lim), lim)
    if use_model:
        _step_reference_model(gains, sp, mem)


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def _step_reference_model(gains, sp, mem):
    """x_m <- A_d x_m - B_d K_p (x_m - x_hat), in place in ``mem``.

    Packed as ``(A_d - B_d K_p) x_m + B_d K_p x_hat`` with the yaw setpoint
    taken within half a turn of the model's yaw, which is the wrapped yaw
    error. The model is the linear closed loop at zero yaw, so its x-y axes
    are the world's and no heading turn applies.
    """
    model = mem[_M_MODEL:]
    # Work row: the model state (12), the setpoint targets (4), the new state (12).
    work = np.empty(2 * L.N_STATE + L.N_SETPOINT)
    src = work[: L.N_STATE + L.N_SETPOINT]
    new = work[L.N_STATE + L.N_SETPOINT :]
    src[: L.N_STATE] = model
    src[L.N_STATE + 0] = sp[L.SP_X]
    src[L.N_STATE + 1] = sp[L.SP_Y]
    src[L.N_STATE + 2] = sp[L.SP_Z]
    src[L.N_STATE + 3] = model[L.PSI] - wrap_angle(model[L.PSI] - sp[L.SP_YAW])
    new[:] = 0.0
    for k in range(int(gains[_NNZ])):
        t = _TRIPLETS + 3 * k
        new[int(gains[t])] += gains[t + 2] * src[int(gains[t + 1])]
    model[:] = new
