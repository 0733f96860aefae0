"""Waypoint schedules: each drone holds its latest waypoint."""

from __future__ import annotations

import numpy as np

from formflight.dynamics import layout as L
from formflight.planning.base import Inbox, PlannerBase


class WaypointPlanner(PlannerBase):
    """Setpoints from per-drone waypoint lists, held from each waypoint's time on.

    Parameters
    ----------
    times : list of ndarray (K_i,)
        Waypoint times of each drone [s], increasing, the first at 0.
    setpoints : list of ndarray (K_i, 4)
        ``[x, y, z, yaw]`` of each waypoint [m, rad].
    """

    def __init__(self, times: list[np.ndarray], setpoints: list[np.ndarray]) -> None:
        n = len(times)
        k = max(len(t) for t in times)
        self._times = np.full((n, k), np.inf)
        self._setpoints = np.zeros((n, k, L.N_SETPOINT))
        for i, (t, sp) in enumerate(zip(times, setpoints, strict=True)):
            self._times[i, : len(t)] = t
            self._setpoints[i, : len(t)] = sp
            self._setpoints[i, len(t) :] = sp[-1]
        self._rows = np.arange(n)

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        """The waypoint in force at ``inbox.time`` for every drone, ``(N, 4)``."""
        idx = np.maximum((self._times <= inbox.time + 1e-12).sum(axis=1) - 1, 0)
        return np.ascontiguousarray(self._setpoints[self._rows, idx])
