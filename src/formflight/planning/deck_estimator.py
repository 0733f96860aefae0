"""Estimate a deck's motion from its measured centre positions (ours; docs/landing.md).

The landing leader measures the deck's translational coordinates every
planner tick. To lead the deck it needs a model of that motion, so it fits
the deck family of ``dynamics.deck`` to what it has measured so far: x a
ramp, y a ramp plus a sinusoid (sway), z a constant plus a sinusoid (heave).
Each sinusoid's frequency is the best least-squares fit over a grid from the
lowest frequency the record can show (half a cycle in it) to 2 Hz, refined
by a bounded scalar search; amplitude and phase then follow linearly. An
oscillation whose fitted amplitude is under ``MIN_AMPLITUDE`` is taken as
none.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar

from formflight.dynamics.deck import Deck

MIN_AMPLITUDE = 0.005  # m
MAX_FREQUENCY = 2.0  # Hz
_GRID = 200


def _fit(t: np.ndarray, y: np.ndarray, ramp: bool, w: float) -> tuple[np.ndarray, float]:
    """Least-squares ``[c0, (c1,) a, b]`` of ``c0 (+ c1 t) + a sin(w t) + b cos(w t)``, residual."""
    cols = [np.ones_like(t)] + ([t] if ramp else []) + [np.sin(w * t), np.cos(w * t)]
    basis = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(basis, y)
    return coef, float(np.sum((basis @ coef - y) ** 2))


def _oscillation(t: np.ndarray, y: np.ndarray, ramp: bool) -> tuple[np.ndarray, float]:
    """Best fit over frequency: coefficients and angular frequency (0 for none)."""
    span = t[-1] - t[0]
    lo = 2.0 * math.pi * max(0.5 / span, 1e-3)
    hi = 2.0 * math.pi * MAX_FREQUENCY
    if lo >= hi:
        return np.zeros(4 if ramp else 3), 0.0
    grid = np.geomspace(lo, hi, _GRID)
    cost = np.array([_fit(t, y, ramp, w)[1] for w in grid])
    k = int(np.argmin(cost))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, _GRID - 1)]
    best = minimize_scalar(lambda w: _fit(t, y, ramp, w)[1], bounds=(a, b), method="bounded")
    w = float(best.x)
    coef, _ = _fit(t, y, ramp, w)
    return coef, w


class DeckEstimator:
    """Fits the deck family to measured centre positions, one sample per call.

    Parameters
    ----------
    length, width : float
        The deck's size [m] (its geometry is known; its motion is not).
    window : float
        Only the last ``window`` seconds of samples are fitted [s].
    """

    def __init__(self, length: float, width: float, window: float = 30.0) -> None:
        self._size = (length, width)
        self._window = window
        self._t: list[float] = []
        self._p: list[np.ndarray] = []

    def update(self, t: float, centre: np.ndarray) -> None:
        """Record the measured deck centre ``[x, y, z]`` at time t."""
        self._t.append(float(t))
        self._p.append(np.asarray(centre[:3], dtype=float).copy())

    def model(self) -> Deck:
        """The deck motion that best fits the record (constant at the last sample if one)."""
        t = np.array(self._t)
        p = np.array(self._p)
        keep = t >= t[-1] - self._window
        t, p = t[keep], p[keep]
        length, width = self._size
        if t.size < 8:
            x, y, z = p[-1]
            return Deck(position=(x, y, z), velocity=(0.0, 0.0), heave_amplitude=0.0,
                        length=length, width=width)  # fmt: skip
        vx_fit = np.polyfit(t, p[:, 0], 1)
        (y0, vy, ys, yc), ws = _oscillation(t, p[:, 1], ramp=True)
        (z0, zs, zc), wh = _oscillation(t, p[:, 2], ramp=False)
        sway, heave = math.hypot(ys, yc), math.hypot(zs, zc)
        if sway < MIN_AMPLITUDE:
            y0, vy = np.polyfit(t, p[:, 1], 1)[::-1]
            sway = 0.0
        if heave < MIN_AMPLITUDE:
            z0, heave = float(p[:, 2].mean()), 0.0
        return Deck(
            position=(float(vx_fit[1]), float(y0), float(z0)),
            velocity=(float(vx_fit[0]), float(vy)),
            heave_amplitude=heave,
            heave_frequency=wh / (2.0 * math.pi) if heave else 0.0,
            heave_phase=math.atan2(zc, zs) if heave else 0.0,
            sway_amplitude=sway,
            sway_frequency=ws / (2.0 * math.pi) if sway else 0.0,
            sway_phase=math.atan2(yc, ys) if sway else 0.0,
            length=length,
            width=width,
        )
