"""A moving, oscillating landing deck (Publication III, thesis section 5.3).

The thesis lands its swarm on a surface that moves at constant speed and
oscillates, but gives neither the motion's form nor its numbers; both are
ours (docs/landing.md). The deck is a flat, level rectangle whose centre moves
as

    x(t) = x0 + vx t
    y(t) = y0 + vy t + A_s sin(2 pi f_s t + phi_s)      (sway, along world y)
    z(t) = z0 + A_h sin(2 pi f_h t + phi_h)             (heave)

``Deck`` is the Python form (the planner and the metrics use it, vectorised
over time); ``deck_state`` and ``surface_height`` are the compiled form the
kernel evaluates from ``Deck.packed()``. A test checks that the two agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from formflight._jit import FASTMATH

# Packed deck row: present flag, centre at t = 0, velocity, heave and sway
# (amplitude [m], angular frequency [rad/s], phase [rad]), half length and width [m].
(D_ON, D_X0, D_Y0, D_Z0, D_VX, D_VY, D_HEAVE_A, D_HEAVE_W, D_HEAVE_PH, D_SWAY_A, D_SWAY_W,
 D_SWAY_PH, D_HALF_L, D_HALF_W) = range(14)  # fmt: skip
N_DECK = 14
# Columns of ``Deck.state`` and ``deck_state``: centre position and velocity.
DS_X, DS_Y, DS_Z, DS_VX, DS_VY, DS_VZ = range(6)
N_DECK_STATE = 6


@dataclass(frozen=True)
class Deck:
    """A level rectangular deck moving at constant velocity with heave and sway.

    Attributes
    ----------
    position : tuple of 3 floats
        Centre of the deck surface at t = 0 [m]; z is its mean height.
    velocity : tuple of 2 floats
        Constant horizontal velocity [m/s].
    heave_amplitude, heave_frequency, heave_phase : float
        Vertical oscillation [m], [Hz], [rad].
    sway_amplitude, sway_frequency, sway_phase : float
        Oscillation along world y [m], [Hz], [rad].
    length, width : float
        Extent along world x and y [m].
    """

    position: tuple[float, float, float] = (0.0, 0.0, 0.5)
    velocity: tuple[float, float] = (1.0, 0.0)
    heave_amplitude: float = 0.15
    heave_frequency: float = 0.3
    heave_phase: float = 0.0
    sway_amplitude: float = 0.0
    sway_frequency: float = 0.1
    sway_phase: float = 0.0
    length: float = 6.0
    width: float = 4.0

    def state(self, t: float | np.ndarray) -> np.ndarray:
        """Centre position and velocity ``(..., 6)`` at time(s) t [m, m/s]."""
        t = np.asarray(t, dtype=float)
        wh = 2.0 * math.pi * self.heave_frequency
        ws = 2.0 * math.pi * self.sway_frequency
        x0, y0, z0 = self.position
        vx, vy = self.velocity
        out = np.empty((*t.shape, N_DECK_STATE))
        out[..., DS_X] = x0 + vx * t
        out[..., DS_Y] = y0 + vy * t + self.sway_amplitude * np.sin(ws * t + self.sway_phase)
        out[..., DS_Z] = z0 + self.heave_amplitude * np.sin(wh * t + self.heave_phase)
        out[..., DS_VX] = vx
        out[..., DS_VY] = vy + self.sway_amplitude * ws * np.cos(ws * t + self.sway_phase)
        out[..., DS_VZ] = self.heave_amplitude * wh * np.cos(wh * t + self.heave_phase)
        return out

    def covers(self, t: float | np.ndarray, xy: np.ndarray) -> np.ndarray:
        """Whether points ``xy`` (..., 2) lie over the deck at time(s) t."""
        c = self.state(t)
        xy = np.asarray(xy, dtype=float)
        return (np.abs(xy[..., 0] - c[..., DS_X]) <= 0.5 * self.length) & (
            np.abs(xy[..., 1] - c[..., DS_Y]) <= 0.5 * self.width
        )

    def packed(self) -> np.ndarray:
        """The ``(N_DECK,)`` row the kernel reads."""
        row = np.zeros(N_DECK)
        row[D_ON] = 1.0
        row[D_X0 : D_Z0 + 1] = self.position
        row[D_VX : D_VY + 1] = self.velocity
        row[D_HEAVE_A] = self.heave_amplitude
        row[D_HEAVE_W] = 2.0 * math.pi * self.heave_frequency
        row[D_HEAVE_PH] = self.heave_phase
        row[D_SWAY_A] = self.sway_amplitude
        row[D_SWAY_W] = 2.0 * math.pi * self.sway_frequency
        row[D_SWAY_PH] = self.sway_phase
        row[D_HALF_L] = 0.5 * self.length
        row[D_HALF_W] = 0.5 * self.width
        return row


NO_DECK = np.zeros(N_DECK)
"""The packed row of a scenario without a deck."""


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def deck_state(d, t, out):
    """Compiled ``Deck.state`` for one time from the packed row ``d`` into ``out`` (6,)."""
    sh = d[D_HEAVE_W] * t + d[D_HEAVE_PH]
    ss = d[D_SWAY_W] * t + d[D_SWAY_PH]
    out[DS_X] = d[D_X0] + d[D_VX] * t
    out[DS_Y] = d[D_Y0] + d[D_VY] * t + d[D_SWAY_A] * math.sin(ss)
    out[DS_Z] = d[D_Z0] + d[D_HEAVE_A] * math.sin(sh)
    out[DS_VX] = d[D_VX]
    out[DS_VY] = d[D_VY] + d[D_SWAY_A] * d[D_SWAY_W] * math.cos(ss)
    out[DS_VZ] = d[D_HEAVE_A] * d[D_HEAVE_W] * math.cos(sh)


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def surface_height(d, ground_z, t, x, y, centre):
    """Surface under (x, y) at time t: ``(height [m], over_deck)``.

    The deck's height and True where the point lies over the deck, else
    ``ground_z`` and False. Whenever the scenario has a deck, ``centre`` (6,)
    is filled with the deck's state at t.
    """
    if d[D_ON] == 0.0:
        return ground_z, False
    deck_state(d, t, centre)
    if abs(x - centre[DS_X]) <= d[D_HALF_L] and abs(y - centre[DS_Y]) <= d[D_HALF_W]:
        return centre[DS_Z], True
    return ground_z, False
