"""Compiled passes over a chunk of samples for ``metrics.stream``: running sums, step response.

``accumulate``, per drone over the chunk's samples in order: path length,
squared tracking error, kinetic energy (sum and largest) and rotor energy
(left Riemann sum of the ideal induced power). Each sample's quantity is
computed as ``metrics.energy`` and ``metrics.summary`` compute it, term for
term in the same order, so the largest kinetic energy and the last error are
the same floats; the sums run sample by sample, which numpy's whole-array sums
do not, and the rotor power takes ``T sqrt(T)`` for numpy's ``T ** 1.5`` (within
an ulp; it enters only the energy's sum).

``track_step``: ``metrics.step``'s step response of every drone in one pass.
The step is found on the way (the last setpoint change, or the fixed sample),
and the response is measured from it against the setpoint in force, the final
one if it stays so: whenever a drone's setpoint changes at all, its measurement
starts again from that sample. At the end only a drone whose setpoint changed
after its step sample, by no more than ``SETPOINT_TOL`` or after a fixed step
sample, lacks the samples from its step to that change, measured against the
final setpoint; ``measure`` takes them when they are read again.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from formflight.dynamics import layout as L
from formflight.metrics.step import RISE_LIMITS, SETPOINT_TOL


@nb.njit(cache=True)
def accumulate(states, setpoints, thrusts, time, last, mass, inertia, scale, sums):
    """Add chunk ``(M, N, ...)`` to ``sums`` ``(6, N)`` in place; ``last`` carries the chunk before.

    ``last`` ``(N, 4 + 1)``: the previous sample's position and rotor power, and in
    ``last[0, 4]`` its time (NaN before the first chunk). ``sums`` rows: distance,
    squared error, kinetic sum, kinetic max, rotor energy, last error.
    """
    m, n = states.shape[0], states.shape[1]
    t_prev = last[0, 4]
    for t in range(m):
        dt = time[t] - t_prev
        for i in range(n):
            x = states[t, i, L.X]
            y = states[t, i, L.Y]
            z = states[t, i, L.Z]
            if math.isfinite(t_prev):
                dx = x - last[i, 0]
                dy = y - last[i, 1]
                dz = z - last[i, 2]
                sums[0, i] += math.sqrt((dx * dx + dy * dy) + dz * dz)
                sums[4, i] += dt * last[i, 3]
            ex = x - setpoints[t, i, L.SP_X]
            ey = y - setpoints[t, i, L.SP_Y]
            ez = z - setpoints[t, i, L.SP_Z]
            err = math.sqrt((ex * ex + ey * ey) + ez * ez)
            sums[1, i] += err**2
            sums[5, i] = err
            vx = states[t, i, L.VX]
            vy = states[t, i, L.VY]
            vz = states[t, i, L.VZ]
            wx = states[t, i, L.WX]
            wy = states[t, i, L.WY]
            wz = states[t, i, L.WZ]
            rot = (inertia[i, 0] * wx * wx + inertia[i, 1] * wy * wy) + inertia[i, 2] * wz * wz
            kinetic = 0.5 * mass[i] * ((vx * vx + vy * vy) + vz * vz) + 0.5 * rot
            sums[2, i] += kinetic
            sums[3, i] = max(sums[3, i], kinetic)
            power = 0.0
            for r in range(thrusts.shape[2]):
                # T sqrt(T), not T ** 1.5: a sixth of pow's time, and within an ulp of it.
                thrust = max(thrusts[t, i, r], 0.0)
                power += thrust * math.sqrt(thrust)
            last[i, 0] = x
            last[i, 1] = y
            last[i, 2] = z
            last[i, 3] = power / scale[i]
        t_prev = time[t]
    last[0, 4] = t_prev


def new_sums(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Empty ``sums`` and ``last`` for ``accumulate``: nothing seen yet."""
    sums = np.zeros((6, n))
    sums[3] = -np.inf
    last = np.zeros((n, 5))
    last[0, 4] = np.nan
    return sums, last


class StepTrack(NamedTuple):
    """Each drone's step as found so far (``track_step``), ``(N,)`` or ``(N, 3)`` arrays.

    Attributes
    ----------
    k : int64
        The step sample: the last sample whose setpoint moved by more than
        ``SETPOINT_TOL`` (0 if none), or the fixed one.
    before : float (N, 3)
        The setpoint before the step; the first position where there is no step [m].
    at_step : float (N, 3)
        The position at the step sample [m].
    setpoint : float (N, 3)
        The setpoint at the last sample seen [m], the final one at the end.
    segment : int64
        The first sample since which the setpoint is exactly ``setpoint``.
    direction : float (N, 3)
        ``setpoint - before`` [m], the step if ``setpoint`` is final.
    size : float
        Its norm [m].
    safe : float
        ``size``, or 1 where it is at most ``SETPOINT_TOL`` (no step).
    """

    k: np.ndarray
    before: np.ndarray
    at_step: np.ndarray
    setpoint: np.ndarray
    segment: np.ndarray
    direction: np.ndarray
    size: np.ndarray
    safe: np.ndarray


class Response(NamedTuple):
    """What the samples measured so far say of each drone's step response ``(N,)``.

    ``last_out``: the last sample outside the settling band; ``first_low``,
    ``first_high``: the first at 10 % and 90 % of the step (int64, -1 for none);
    ``peak``: the largest progress along the step [m] (-inf for none).
    """

    last_out: np.ndarray
    first_low: np.ndarray
    first_high: np.ndarray
    peak: np.ndarray


def new_step(n: int, fixed: int) -> tuple[StepTrack, Response]:
    """``track_step``'s records before the first sample; ``fixed``: the step sample, or -1."""
    track = StepTrack(
        k=np.full(n, max(fixed, 0), dtype=np.int64),
        before=np.zeros((n, 3)),
        at_step=np.zeros((n, 3)),
        setpoint=np.zeros((n, 3)),
        segment=np.zeros(n, dtype=np.int64),
        direction=np.zeros((n, 3)),
        size=np.zeros(n),
        safe=np.ones(n),
    )
    return track, new_response(n)


def new_response(n: int) -> Response:
    """A ``Response`` of no samples."""
    none = np.full(n, -1, dtype=np.int64)
    return Response(none, none.copy(), none.copy(), np.full(n, -np.inf))


@nb.njit(cache=True)
def _restart(track, response, i):
    """Measure drone i afresh against its setpoint now (``step._step_arrays``'s d, size, safe)."""
    for c in range(3):
        track.direction[i, c] = track.setpoint[i, c] - track.before[i, c]
    dx, dy, dz = track.direction[i, 0], track.direction[i, 1], track.direction[i, 2]
    size = math.sqrt((dx * dx + dy * dy) + dz * dz)
    track.size[i] = size
    track.safe[i] = size if size > SETPOINT_TOL else 1.0
    response.last_out[i] = -1
    response.first_low[i] = -1
    response.first_high[i] = -1
    response.peak[i] = -np.inf


@nb.njit(cache=True)
def _observe(track, response, i, j, x, y, z, band):
    """Sample j of drone i at (x, y, z), measured as ``step._step_arrays`` measures it."""
    ex = x - track.setpoint[i, 0]
    ey = y - track.setpoint[i, 1]
    ez = z - track.setpoint[i, 2]
    safe = track.safe[i]
    # Strict "<" inside, as step_info counts |y/yf - 1| >= band as outside.
    if math.sqrt((ex * ex + ey * ey) + ez * ez) / safe >= band:
        response.last_out[i] = j
    qx = x - track.at_step[i, 0]
    qy = y - track.at_step[i, 1]
    qz = z - track.at_step[i, 2]
    d = track.direction
    progress = ((qx * d[i, 0] + qy * d[i, 1]) + qz * d[i, 2]) / safe
    size = track.size[i]
    if response.first_low[i] < 0 and progress >= RISE_LIMITS[0] * size:
        response.first_low[i] = j
    if response.first_high[i] < 0 and progress >= RISE_LIMITS[1] * size:
        response.first_high[i] = j
    peak = response.peak[i]
    if not math.isnan(peak) and (math.isnan(progress) or progress > peak):
        response.peak[i] = progress  # a NaN stays, as numpy's max keeps it


@nb.njit(cache=True)
def track_step(states, setpoints, first, fixed, band, track, response):
    """Take samples ``first ..`` (``(M, N, ...)``) into ``track`` and ``response`` in place.

    ``fixed``: the fixed step sample, or -1 to take each drone's last setpoint
    change; ``band``: the settling band, relative to the step.
    """
    m, n = states.shape[0], states.shape[1]
    for t in range(m):
        j = first + t
        for i in range(n):
            x = states[t, i, L.X]
            y = states[t, i, L.Y]
            z = states[t, i, L.Z]
            rx = setpoints[t, i, L.SP_X]
            ry = setpoints[t, i, L.SP_Y]
            rz = setpoints[t, i, L.SP_Z]
            # The setpoint before this sample; at the first, the position (no step yet).
            if j == 0:
                sx, sy, sz = x, y, z
            else:
                sx, sy, sz = track.setpoint[i, 0], track.setpoint[i, 1], track.setpoint[i, 2]
            step = j == 0 or j == fixed
            changed = j > 0 and not (rx == sx and ry == sy and rz == sz)
            if changed:
                track.segment[i] = j
                dx, dy, dz = rx - sx, ry - sy, rz - sz
                if fixed < 0 and math.sqrt((dx * dx + dy * dy) + dz * dz) > SETPOINT_TOL:
                    track.k[i] = j
                    step = True
            if step:
                track.before[i, 0], track.before[i, 1], track.before[i, 2] = sx, sy, sz
                track.at_step[i, 0], track.at_step[i, 1], track.at_step[i, 2] = x, y, z
            if step or changed:
                track.setpoint[i, 0], track.setpoint[i, 1], track.setpoint[i, 2] = rx, ry, rz
                _restart(track, response, i)
            if j >= track.k[i] and j >= track.segment[i]:
                _observe(track, response, i, j, x, y, z, band)


@nb.njit(cache=True)
def measure(states, first, start, stop, band, track, response):
    """Take samples ``first ..`` of each drone i from ``start[i]`` to before ``stop[i]``
    into ``response``, against the final ``track``."""
    m, n = states.shape[0], states.shape[1]
    for t in range(m):
        j = first + t
        for i in range(n):
            if start[i] <= j < stop[i]:
                x = states[t, i, L.X]
                y = states[t, i, L.Y]
                z = states[t, i, L.Z]
                _observe(track, response, i, j, x, y, z, band)
