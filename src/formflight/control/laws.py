"""Dispatch from a controller's kind code to its compiled law, and the array API.

The built-in laws are dispatched on their kind code inside the cached
compiled functions. A registered law (``control.registry``) takes the place
of the dispatch in an uncached copy of the functions that call it
(``dispatch_to`` and ``_variant.rebuild``).
"""

from __future__ import annotations

import functools
from typing import Any

import numba as nb
import numpy as np

from formflight import _variant
from formflight.control.base import LQR, SMC, ControllerDesign
from formflight.control.lqr import lqr_row
from formflight.control.registry import law_of_kind
from formflight.control.smc import smc_row
from formflight.dynamics import layout as L
from formflight.errors import InvalidArgumentError


@nb.njit(cache=True, inline="always")
def control_row(kind, gains, x, sp, mem, saturated, dt, u):
    """Run the law of controller ``kind`` for one drone (see ``control.base``)."""
    if kind == LQR:
        lqr_row(gains, x, sp, mem, saturated, dt, u)
    elif kind == SMC:
        smc_row(gains, x, sp, mem, saturated, dt, u)
    else:
        u[:] = np.nan


@functools.cache
def dispatch_to(law: Any) -> Any:
    """A stand-in for ``control_row`` that runs the compiled ``law`` whatever the kind.

    Cached per law, so every copy of the loop compiled for one law calls one function.
    """

    @nb.njit(inline="always")
    def control_row(kind, gains, x, sp, mem, saturated, dt, u):
        law(gains, x, sp, mem, saturated, dt, u)

    return control_row


@nb.njit(cache=True)
def _apply_all(kind, gains, x, sp, mem, saturated, dt, u):
    for i in range(x.shape[0]):
        control_row(kind, gains, x[i], sp[i], mem[i], saturated[i], dt, u[i])


@functools.cache
def _apply_all_for(law: Any) -> Any:
    """``_apply_all`` compiled with the registered ``law`` in place of the dispatch."""
    return _variant.rebuild(globals(), {"control_row": dispatch_to(law)})["_apply_all"]


def apply(
    design: ControllerDesign,
    state: np.ndarray,
    setpoint: np.ndarray,
    memory: np.ndarray,
    dt: float,
    saturated: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One step of the control law over a swarm.

    Parameters
    ----------
    design : ControllerDesign
        A built-in or registered law's design.
    state : ndarray (N, 12)
        Measured state, eq. (7).
    setpoint : ndarray (N, 4)
        ``[x, y, z, yaw]`` [m, m, m, rad].
    memory : ndarray (N, M)
        Controller memory before the step (not modified).
    dt : float
        Controller period [s].
    saturated : ndarray (N,) of bool, optional
        Whether each drone's previous allocation saturated (anti-windup).

    Returns
    -------
    u : ndarray (N, 4)
        ``[T, Mx, My, Mz]`` [N, N m].
    memory : ndarray (N, M)
        Controller memory after the step.

    Raises
    ------
    ValueError
        An array of the wrong shape (a programming error).
    """
    x = np.atleast_2d(np.asarray(state, dtype=float))
    n = x.shape[0]
    sp = np.atleast_2d(np.asarray(setpoint, dtype=float))
    mem = np.array(memory, dtype=float, copy=True)
    # Errors of a caller of this function, not of a file: no scenario key reaches these arrays
    # (the simulator calls the compiled law itself). Checked because the
    # compiled loop does not check bounds.
    if x.shape != (n, L.N_STATE) or sp.shape != (n, L.N_SETPOINT):
        raise InvalidArgumentError(
            f"state and setpoint must be (N, 12) and (N, 4), got {x.shape}, {sp.shape}"
        )
    if mem.shape != (n, design.memory_size):
        raise InvalidArgumentError(
            f"memory must have shape {(n, design.memory_size)}, got {mem.shape}"
        )
    sat = np.zeros(n, dtype=np.bool_) if saturated is None else np.asarray(saturated, bool)
    if sat.shape != (n,):
        raise InvalidArgumentError(f"saturated must have shape {(n,)}, got {sat.shape}")
    u = np.empty((n, L.N_INPUT))
    loop = _apply_all if design.kind in (LQR, SMC) else _apply_all_for(law_of_kind(design.kind))
    loop(design.kind, design.packed(), x, sp, mem, sat, dt, u)
    return u, mem
