"""Counter-based Gaussian noise for the compiled loop.

A draw is a pure function of (key, drone, step, channel): the same numbers
whatever the thread count or swarm size, so a batch equals single runs. The
key itself comes from the scenario's seeded ``numpy.random.Generator``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TWO53 = 1.0 / 9007199254740992.0


@nb.njit(cache=True, inline="always")
def _mix(z):
    """The splitmix64 finaliser, a bijective 64-bit mix."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@nb.njit(cache=True, inline="always")
def _uniform(key, a, b, c):
    z = _mix(key ^ _mix(np.uint64(a) * _GOLDEN + _mix(np.uint64(b) * _GOLDEN + np.uint64(c))))
    return (np.float64(z >> _S11) + 1.0) * _TWO53  # in (0, 1]


@nb.njit(cache=True, inline="always")
def normal(key, drone, step, channel):
    """A standard normal draw for (drone, step, channel), by Box-Muller."""
    u1 = _uniform(key, drone, step, 2 * channel)
    u2 = _uniform(key, drone, step, 2 * channel + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
