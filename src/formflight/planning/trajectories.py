"""Straight-line transitions from an assignment, their separation, and a planner that flies them.

How the survivors of a reconfiguration (Publication V, docs/reconfiguration.md)
reach their new slots. Each drone flies the straight line from its start to its
assigned slot, :math:`p_i(t) = a_i + s(\\tau_i) (b_i - a_i)` with
:math:`\\tau_i = (t - t_0) / T_i` clipped to [0, 1], under one of two time
scalings :math:`s`:

``"linear"``
    :math:`s(\\tau) = \\tau`: constant speed :math:`d_i / T_i`.
``"min_jerk"``
    The quintic :math:`s(\\tau) = 10\\tau^3 - 15\\tau^4 + 6\\tau^5` (Flash and
    Hogan's minimum-jerk profile): zero velocity and acceleration at both
    ends, peak speed :math:`\\tfrac{15}{8} d_i / T_i` at mid-way.

and one of two timings, given each drone's speed limit :math:`v_i`:

*synchronized*
    all drones start and arrive together, at the time the longest move needs,
    :math:`T = \\max_i c\\, d_i / v_i` (c = 1 linear, 15/8 minimum jerk);
*own speed*
    each drone at its own limit, :math:`T_i = c\\, d_i / v_i`; it then holds.

The thesis gives no trajectories for reconfiguration; these are ours
(``docs/reconfiguration.md``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from formflight.dynamics import layout as L
from formflight.errors import FormflightError
from formflight.planning.base import Inbox, PlannerBase
from formflight.planning.transitions import synchronized_min_separation

Profile = Literal["linear", "min_jerk"]
PROFILES: tuple[str, ...] = ("linear", "min_jerk")
# Peak speed over mean speed of each time scaling.
PEAK_FACTOR = {"linear": 1.0, "min_jerk": 15.0 / 8.0}
# Pairs per block in the sampled separation check, to bound memory.
_BLOCK = 256


def time_scaling(tau: np.ndarray, profile: Profile) -> tuple[np.ndarray, np.ndarray]:
    """Progress :math:`s(\\tau)` and its derivative :math:`ds/d\\tau` for tau in [0, 1].

    Parameters
    ----------
    tau : ndarray
        Normalised time, clipped to [0, 1] here.
    profile : {"linear", "min_jerk"}

    Returns
    -------
    s, ds : ndarray, like ``tau``
    """
    t = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    if profile == "linear":
        return t, np.where((tau >= 0) & (tau < 1), 1.0, 0.0)
    if profile == "min_jerk":
        return t**3 * (10 - 15 * t + 6 * t**2), 30 * t**2 * (1 - t) ** 2
    raise FormflightError(f"unknown profile {profile!r}; one of {', '.join(PROFILES)}")


@dataclass(frozen=True)
class Transition:
    """Straight-line moves of a swarm, one row per drone.

    Attributes
    ----------
    starts, goals : ndarray (n, 3)
        Start and goal of each drone [m; world].
    durations : ndarray (n,)
        Flight time of each drone's move [s]; 0 for a drone that does not move.
    start_time : float
        When every move begins [s].
    profile : {"linear", "min_jerk"}
    """

    starts: np.ndarray
    goals: np.ndarray
    durations: np.ndarray
    start_time: float
    profile: Profile

    @property
    def end_time(self) -> float:
        """When the last drone arrives [s]."""
        return self.start_time + float(self.durations.max(initial=0.0))

    @property
    def synchronized(self) -> bool:
        """Whether every moving drone starts and arrives together (shared progress)."""
        moving = self.durations[np.linalg.norm(self.goals - self.starts, axis=1) > 0]
        return bool(moving.size == 0 or np.all(moving == moving[0]))

    def _tau(self, time: np.ndarray) -> np.ndarray:
        t = np.asarray(time, dtype=float)[..., None] - self.start_time  # (..., n)
        safe = np.where(self.durations > 0, self.durations, 1.0)
        return np.where(self.durations > 0, t / safe, np.where(t >= 0, 1.0, 0.0))

    def position(self, time: float | np.ndarray) -> np.ndarray:
        """Positions at ``time`` (scalar or (K,)) [s]: ``(n, 3)`` or ``(K, n, 3)`` [m]."""
        s, _ = time_scaling(self._tau(np.asarray(time)), self.profile)
        return self.starts + s[..., None] * (self.goals - self.starts)

    def velocity(self, time: float | np.ndarray) -> np.ndarray:
        """Velocities at ``time`` (scalar or (K,)) [s]: ``(n, 3)`` or ``(K, n, 3)`` [m/s]."""
        _, ds = time_scaling(self._tau(np.asarray(time)), self.profile)
        safe = np.where(self.durations > 0, self.durations, 1.0)
        rate = np.where(self.durations > 0, 1.0 / safe, 0.0)
        return (ds * rate)[..., None] * (self.goals - self.starts)

    def peak_speeds(self) -> np.ndarray:
        """Each drone's largest speed along its move, in closed form, ``(n,)`` [m/s]."""
        d = np.linalg.norm(self.goals - self.starts, axis=1)
        safe = np.where(self.durations > 0, self.durations, 1.0)
        return np.where(self.durations > 0, PEAK_FACTOR[self.profile] * d / safe, 0.0)


def _speeds(max_speed: float | np.ndarray, n: int) -> np.ndarray:
    v = np.broadcast_to(np.asarray(max_speed, dtype=float), (n,))
    if not np.all(v > 0):
        raise FormflightError("speed limits must be positive")
    return v


def plan_transition(
    starts: np.ndarray,
    goals: np.ndarray,
    max_speed: float | np.ndarray,
    profile: Profile = "min_jerk",
    synchronized: bool = True,
    start_time: float = 0.0,
) -> Transition:
    """Straight-line moves with the given time scaling and timing.

    Parameters
    ----------
    starts, goals : ndarray (n, 3)
        Start and assigned slot of each drone [m].
    max_speed : float or ndarray (n,)
        Speed limit of each drone [m/s]; no drone exceeds its own.
    profile : {"linear", "min_jerk"}
    synchronized : bool
        True: all arrive together when the slowest-to-finish can
        (:math:`T = \\max_i c d_i / v_i`); False: each at its own limit.
    start_time : float
        When the moves begin [s].

    Returns
    -------
    Transition
    """
    a = np.asarray(starts, dtype=float)
    b = np.asarray(goals, dtype=float)
    if a.ndim != 2 or a.shape != b.shape or a.shape[1] != 3:
        raise FormflightError(f"starts and goals must both be (n, 3), got {a.shape}, {b.shape}")
    if profile not in PROFILES:
        raise FormflightError(f"unknown profile {profile!r}; one of {', '.join(PROFILES)}")
    need = PEAK_FACTOR[profile] * np.linalg.norm(b - a, axis=1) / _speeds(max_speed, a.shape[0])
    durations = np.full_like(need, need.max(initial=0.0)) if synchronized else need
    return Transition(a, b, durations, float(start_time), profile)


@dataclass(frozen=True)
class Separation:
    """Least pairwise distance along a transition.

    Attributes
    ----------
    min_distance : float
        Least distance between any two drones [m] (sampled: least over the samples).
    exact : bool
        True when computed in closed form.
    error_bound : float
        The true least distance is at least ``min_distance - error_bound`` [m]; 0 if exact.
    """

    min_distance: float
    exact: bool
    error_bound: float


def transition_separation(transition: Transition, resolution: float = 1e-3) -> Separation:
    """Least pairwise distance along a transition, exact where the motion allows.

    Exact when all drones share one progress :math:`s(t)` (synchronized, any
    profile: :func:`transitions.synchronized_min_separation`), and for the
    linear profile with own speeds, where between consecutive arrival times
    every drone moves at a constant velocity or holds, so each interval is a
    synchronized straight-line problem of its own. Otherwise (minimum jerk,
    own speeds) it samples time densely: the relative speed of two drones is
    at most :math:`2 v_{max}`, so samples :math:`\\Delta t` apart miss the
    true minimum by at most :math:`v_{max} \\Delta t`, kept below
    ``resolution``.

    Parameters
    ----------
    transition : Transition
    resolution : float
        Largest allowed ``error_bound`` of a sampled check [m].

    Returns
    -------
    Separation
    """
    tr = transition
    if tr.synchronized:
        return Separation(synchronized_min_separation(tr.starts, tr.goals), True, 0.0)
    if tr.profile == "linear":
        breaks = np.unique(np.concatenate([[0.0], tr.durations])) + tr.start_time
        points = tr.position(breaks)
        best = min(
            synchronized_min_separation(points[k], points[k + 1]) for k in range(len(breaks) - 1)
        )
        return Separation(best, True, 0.0)
    vmax = float(tr.peak_speeds().max(initial=0.0))
    steps = max(int(np.ceil(vmax * (tr.end_time - tr.start_time) / resolution)), 1)
    times = np.linspace(tr.start_time, tr.end_time, steps + 1)
    best = np.inf
    for lo in range(0, times.size, _BLOCK):
        best = min(best, sampled_min_separation(tr.position(times[lo : lo + _BLOCK])))
    span = (tr.end_time - tr.start_time) / steps
    return Separation(best, False, vmax * span)


def sampled_min_separation(positions: np.ndarray) -> float:
    """Least distance between two drones over samples ``(K, n, 3)`` [m]; inf if n < 2."""
    p = np.asarray(positions, dtype=float)
    n = p.shape[1]
    if n < 2:
        return np.inf
    i, j = np.triu_indices(n, k=1)
    return float(np.linalg.norm(p[:, i] - p[:, j], axis=-1).min())


class TrajectoryPlanner(PlannerBase):
    """Feeds a transition's positions as setpoints, one row per drone.

    Every drone computes its own row from the shared plan (the assignment
    every survivor computes identically) and the time; it needs no other
    drone's state.

    Parameters
    ----------
    transition : Transition
        The moves; before ``start_time`` a drone holds its start, after its
        arrival its goal.
    yaw : float or ndarray (n,)
        Yaw setpoint [rad].
    """

    def __init__(self, transition: Transition, yaw: float | np.ndarray = 0.0) -> None:
        self.transition = transition
        self._yaw = np.broadcast_to(np.asarray(yaw, dtype=float), transition.durations.shape)

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        """``(n, 4)`` ``[x, y, z, yaw]`` at ``inbox.time``."""
        out = np.empty((self._yaw.shape[0], L.N_SETPOINT))
        out[:, :3] = self.transition.position(inbox.time)
        out[:, 3] = self._yaw
        return out
