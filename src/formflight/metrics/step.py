"""Step-response metrics of a position trajectory: settling, rise time, overshoot.

The definitions follow python-control's ``step_info`` applied to the
projection of the 3-D motion on the step direction; the choices that are
formflight's own (the last setpoint change is the step, settling measured on
the norm of the 3-D error) are listed in ``docs/metrics.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from formflight.errors import InvalidArgumentError

# A setpoint that moves less than this between samples has not changed [m].
SETPOINT_TOL = 1e-9
RISE_LIMITS = (0.1, 0.9)


@dataclass(frozen=True)
class StepMetrics:
    """Step-response characteristics of one drone, or of each drone of a swarm.

    Each field is a float for one drone, or an ``(N,)`` array for a swarm;
    NaN where undefined (no step, or never settled or risen).

    Attributes
    ----------
    step_time_s : float or ndarray (N,)
        Time of the step [s].
    settling_time_s : float or ndarray (N,)
        ``settled_at_s - step_time_s`` [s].
    settled_at_s : float or ndarray (N,)
        First sample time from which the error stays inside the band [s].
    rise_time_s : float or ndarray (N,)
        Time from 10 % to 90 % of the step along its direction [s].
    overshoot_pct : float or ndarray (N,)
        Peak travel beyond the step along its direction [% of the step].
    """

    step_time_s: float | np.ndarray
    settling_time_s: float | np.ndarray
    settled_at_s: float | np.ndarray
    rise_time_s: float | np.ndarray
    overshoot_pct: float | np.ndarray


def step_metrics(
    time: np.ndarray,
    position: np.ndarray,
    setpoint: np.ndarray,
    band: float = 0.02,
    step_time: float | None = None,
) -> StepMetrics:
    r"""Settling time, rise time and overshoot of a response to its last setpoint step.

    The step is the last sample k at which the position setpoint moved by more
    than ``SETPOINT_TOL``; ``d = r[k] - r[k-1]``. Without such a change the
    step is from the initial position to the setpoint at t = 0 (k = 0). With
    ``y(t) = (p(t) - p(t_k)) . d / |d|`` and samples from k on:

    .. math::

        t_s = \min\{t_j : \|p(t_i) - r_{final}\| < b |d| \;\forall i \ge j\} - t_k

        t_r = t(y \ge 0.9 |d|) - t(y \ge 0.1 |d|), \quad
        M_p = 100 \max(0, \max y - |d|) / |d|

    For a 1-D step that starts on the old setpoint these equal
    ``control.step_info(y, t - t_k, yfinal=|d|, SettlingTimeThreshold=b)``.

    Parameters
    ----------
    time : ndarray (T,)
        Sample times [s], increasing.
    position : ndarray (T, 3) or (T, N, 3)
        World positions of one drone, or of N drones [m].
    setpoint : ndarray, same shape as ``position``
        Position setpoints in force at each sample [m].
    band : float
        Settling band relative to the step size (0.02 is 2 %).
    step_time : float, optional
        Measure every drone's step from the first sample at or after this time
        [s] instead of from its last setpoint change: ``d = r_final - r[k-1]``.
        For formations whose setpoints ramp or trail a parent, where the last
        change is tiny.

    Returns
    -------
    StepMetrics
        Float fields for a ``(T, 3)`` input, ``(N,)`` arrays for ``(T, N, 3)``.
    """
    t = np.asarray(time, dtype=float)
    p = np.asarray(position, dtype=float)
    r = np.asarray(setpoint, dtype=float)
    if p.shape != r.shape or p.shape[-1] != 3 or p.ndim not in (2, 3) or p.shape[0] != t.size:
        raise InvalidArgumentError(f"expected (T, 3) or (T, N, 3) with T = {t.size}, got {p.shape}")
    single = p.ndim == 2
    if single:
        p, r = p[:, None, :], r[:, None, :]
    k_fixed = None if step_time is None else int(np.searchsorted(t, step_time - 1e-9))
    if k_fixed is not None and not 0 <= k_fixed < t.size:
        raise InvalidArgumentError(
            f"{step_time} s is outside the samples, [{t[0]:g}, {t[-1]:g}] s",
            key="metrics.step_time",
        )
    fields = _step_arrays(t, p, r, band, k_fixed)
    if single:
        return StepMetrics(*(float(f[0]) for f in fields))
    return StepMetrics(*fields)


def _step_arrays(
    t: np.ndarray, p: np.ndarray, r: np.ndarray, band: float, k_fixed: int | None = None
) -> tuple[np.ndarray, ...]:
    """The five StepMetrics fields as ``(N,)`` arrays for ``(T, N, 3)`` inputs."""
    n_t, n = p.shape[0], p.shape[1]
    cols = np.arange(n)
    if k_fixed is None:
        moved = np.linalg.norm(np.diff(r, axis=0), axis=-1) > SETPOINT_TOL  # (T-1, N)
        has_change = moved.any(axis=0)
        # Last True of each column: the sample where the new setpoint is first in force.
        k = np.where(has_change, n_t - 1 - np.argmax(moved[::-1], axis=0), 0)
    else:
        has_change = np.full(n, k_fixed > 0)
        k = np.full(n, k_fixed)
    before = np.where(has_change[:, None], r[np.maximum(k - 1, 0), cols], p[0])
    final = r[-1]
    d = final - before
    size = np.linalg.norm(d, axis=-1)
    valid = size > SETPOINT_TOL
    safe = np.where(valid, size, 1.0)
    after = np.arange(n_t)[:, None] >= k[None, :]  # (T, N)

    # Settling: strict "<" inside, as step_info counts |y/yf - 1| >= band as outside.
    err = np.linalg.norm(p - final, axis=-1) / safe
    outside = (err >= band) & after
    any_out = outside.any(axis=0)
    last_out = n_t - 1 - np.argmax(outside[::-1], axis=0)
    settled = np.where(any_out, last_out + 1, k)
    settled_ok = valid & (settled < n_t)
    settled_at = np.where(settled_ok, t[np.minimum(settled, n_t - 1)], np.nan)
    step_time = np.where(valid, t[k], np.nan)

    # The dot product term by term in this order, as metrics.accumulate's one pass takes it
    # (einsum's order is its own, and varies with the build).
    q = p - p[k, cols]
    y = ((q[..., 0] * d[:, 0] + q[..., 1] * d[:, 1]) + q[..., 2] * d[:, 2]) / safe
    rise = _first_time(t, (y >= RISE_LIMITS[1] * size) & after) - _first_time(
        t, (y >= RISE_LIMITS[0] * size) & after
    )
    peak = np.max(np.where(after, y, -np.inf), axis=0)
    overshoot = 100.0 * np.maximum(peak - size, 0.0) / safe
    nan = np.full(n, np.nan)
    return (
        step_time,
        settled_at - step_time,
        settled_at,
        np.where(valid, rise, nan),
        np.where(valid, overshoot, nan),
    )


def _first_time(t: np.ndarray, hit: np.ndarray) -> np.ndarray:
    """Time of the first True of each column of ``hit`` ``(T, N)`` [s]; NaN where none."""
    return np.where(hit.any(axis=0), t[np.argmax(hit, axis=0)], np.nan)
