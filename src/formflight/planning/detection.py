"""Engine failure detection from what the swarm can see (Publication IV).

The thesis (section 5.4) says the swarm detects the full failure of an engine
and reforms; how it detects is not given. Our detector reads only what a real
high-level controller has: each drone's own state estimate as it broadcasts
it, and the setpoint that drone was given. Never the simulator's fault table.

A drone is *anomalous* at a tick when

- its tilt (angle between body z and the vertical) exceeds ``tilt``, or
- it is more than ``altitude_drop`` below its altitude setpoint *and* sinking
  faster than ``descent_speed``

(a climb that lags its setpoint, as at take-off, sinks at no speed and is no
alarm). It is declared failed once it has been anomalous without a break for
``latency`` seconds: the confirmation time that filters transients, and the
detection latency of the scenario. Declared failures are final.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from formflight.dynamics import layout as L


@dataclass(frozen=True)
class DetectorSettings:
    """Thresholds of the failure detector; the defaults are ours (``docs/failures.md``).

    Attributes
    ----------
    tilt : float
        Tilt above which a drone is anomalous [rad].
    altitude_drop : float
        Altitude below its setpoint that, while sinking, is anomalous [m].
    descent_speed : float
        Sinking speed that, below the setpoint, is anomalous [m/s].
    latency : float
        How long an anomaly must last before the failure is declared [s].
    """

    tilt: float = 0.6
    altitude_drop: float = 0.3
    descent_speed: float = 0.5
    latency: float = 0.2


def tilt(state: np.ndarray) -> np.ndarray:
    r"""Tilt, the angle between body z and the vertical, ``(N,)`` [rad].

    :math:`\arccos(\cos\theta \cos\phi)` of the state's pitch and roll, eq. (7).
    """
    c = np.cos(state[:, L.THETA]) * np.cos(state[:, L.PHI])
    return np.arccos(np.clip(c, -1.0, 1.0))


def climb_rate(state: np.ndarray) -> np.ndarray:
    r"""World vertical speed, eq. (5): :math:`\dot z = v_x s_\theta - v_y c_\theta s_\phi
    - v_z c_\theta c_\phi`, ``(N,)`` [m/s, up positive]."""
    th, ph = state[:, L.THETA], state[:, L.PHI]
    return (
        state[:, L.VX] * np.sin(th)
        - state[:, L.VY] * np.cos(th) * np.sin(ph)
        - state[:, L.VZ] * np.cos(th) * np.cos(ph)
    )


def world_velocity(state: np.ndarray) -> np.ndarray:
    """World velocity, eq. (5): the body velocities rotated to the world, ``(N, 3)`` [m/s]."""
    th, ph, ps = state[:, L.THETA], state[:, L.PHI], state[:, L.PSI]
    sth, cth, sph, cph = np.sin(th), np.cos(th), np.sin(ph), np.cos(ph)
    sps, cps = np.sin(ps), np.cos(ps)
    vx, vy, vz = state[:, L.VX], state[:, L.VY], state[:, L.VZ]
    return np.column_stack(
        [
            cps * cth * vx
            + (-sps * cph + cps * sth * sph) * vy
            + (sps * sph + cps * sth * cph) * vz,
            sps * cth * vx
            + (cps * cph + sps * sth * sph) * vy
            + (-cps * sph + sps * sth * cph) * vz,
            sth * vx - cth * sph * vy - cth * cph * vz,
        ]
    )


class FailureDetector:
    """Declares drones failed from their broadcast states, one row per drone.

    Parameters
    ----------
    settings : DetectorSettings
    n_drones : int
    """

    def __init__(self, settings: DetectorSettings, n_drones: int) -> None:
        self.settings = settings
        self._since = np.full(n_drones, np.inf)  # start of the running anomaly [s]
        self.failed = np.zeros(n_drones, dtype=bool)

    def anomalous(self, state: np.ndarray, setpoint: np.ndarray) -> np.ndarray:
        """``(N,)`` bool: which drones look wrong now (see the module docstring)."""
        s = self.settings
        below = setpoint[:, L.SP_Z] - state[:, L.Z] > s.altitude_drop
        sinking = -climb_rate(state) > s.descent_speed
        return (tilt(state) > s.tilt) | (below & sinking)

    def update(
        self,
        time: float | np.ndarray,
        state: np.ndarray,
        setpoint: np.ndarray,
        seen: np.ndarray | None = None,
    ) -> np.ndarray:
        """Indices of the drones declared failed at this tick, ``(K,)``.

        Parameters
        ----------
        time : float or ndarray (N,)
            When each state was measured: the tick, or each packet's send time [s]
            (a packet seen again changes nothing).
        state : ndarray (N, 12)
            Each drone's broadcast state, eq. (7).
        setpoint : ndarray (N, 4)
            The setpoint each drone was flying then.
        seen : ndarray (N,) of bool, optional
            Drones someone has heard from; the others are not judged (default all).
        """
        bad = self.anomalous(state, setpoint) & ~self.failed
        if seen is not None:
            bad &= seen
        self._since = np.where(bad, np.minimum(self._since, time), np.inf)
        # A hair under the latency: tick times are sums of floats.
        new = bad & (time - self._since >= self.settings.latency - 1e-9)
        self.failed |= new
        return np.flatnonzero(new)
