"""Fly a reconfiguration: survivors on straight-line transitions, LQR-I, nonlinear plant.

Part of Publication V's reconfiguration study (docs/reconfiguration.md).
:func:`reconfiguration_scenario` builds a leaderless swarm
scenario for the surviving drones; :func:`fly_transition` flies a
:class:`~formflight.planning.trajectories.Transition` in it with
:class:`~formflight.planning.trajectories.TrajectoryPlanner` and measures the
reform with :func:`reform_metrics`.

Choices that are ours (``docs/reconfiguration.md``): the failed drones are
not flown, as if they had left the swarm at the moment of failure (t = 0),
which every survivor learns at once; the survivors hover at their old slots
for ``hold`` seconds, then move; the swarm has reformed when every survivor
is within ``tolerance`` of its slot and stays there to the end of the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from formflight.io.scenario import Scenario, scenario_from_dict
from formflight.metrics import energy, separation
from formflight.planning.trajectories import (
    Separation,
    TrajectoryPlanner,
    Transition,
    transition_separation,
)
from formflight.result import SimResult
from formflight.simulation.run import run

# Ours: the reform tolerance [m], the hover before moving and the time allowed after arrival [s].
TOLERANCE = 0.1
HOLD = 0.5
SETTLE = 4.0


def reconfiguration_tables(
    positions: np.ndarray,
    duration: float,
    name: str = "reconfiguration",
    dt_log: float = 0.02,
    seed: int = 0,
) -> dict[str, Any]:
    """The tables of :func:`reconfiguration_scenario`, to add to before validation."""
    period = 0.05
    duration = math.ceil(duration / period - 1e-9) * period
    drones = [
        {"id": f"s{i}", "initial_position": xyz}
        for i, xyz in enumerate(np.asarray(positions, dtype=float).tolist())
    ]
    return {
        "schema_version": 1,
        "name": name,
        "duration": duration,
        "seed": seed,
        "simulation": {"plant": "nonlinear", "dt_planner": period, "dt_log": dt_log},
        "controller": {"type": "lqr"},
        "drones": {"list": drones},
    }


def reconfiguration_scenario(
    positions: np.ndarray,
    duration: float,
    name: str = "reconfiguration",
    dt_log: float = 0.02,
    seed: int = 0,
) -> Scenario:
    """A leaderless swarm scenario: one drone per row of ``positions``, LQR-I, nonlinear plant.

    Parameters
    ----------
    positions : ndarray (n, 3)
        Initial (hover) positions [m; world].
    duration : float
        Simulated time [s]; rounded up to a whole planner period (0.05 s).
    name : str
        Scenario name.
    dt_log : float
        Logging period [s], a whole multiple of the 5 ms control period.
    seed : int
        Scenario seed (no randomness is used by default).

    Returns
    -------
    Scenario
        Drones ``s0, s1, ...`` in the order of ``positions``, each holding its start.
    """
    tables = reconfiguration_tables(positions, duration, name, dt_log, seed)
    return scenario_from_dict(tables, source=f"<{name}>")


@dataclass(frozen=True)
class ReformMetrics:
    """How a flown reconfiguration went (survivors only).

    Attributes
    ----------
    kinetic_energy_j : float
        Sum over drones of the mean kinetic energy over the reform window [J].
    rotor_energy_j : float
        Sum over drones of the ideal rotor energy over the reform window [J].
    energy_efficiency : float
        Summed straight-line displacement over the window per kJ of that
        rotor energy [m/kJ].
    reform_time_s : float
        From the start of the moves until every drone is within the
        tolerance of its slot for good [s]; NaN if that never happens.
    min_separation_m : float
        Least distance between two drones over the whole flight [m].
    collisions : int
        Pair contact episodes below twice the drone radius.

    The reform window runs from the start of the moves to the reform (to
    the end of the run if the swarm never reforms).
    """

    kinetic_energy_j: float
    rotor_energy_j: float
    energy_efficiency: float
    reform_time_s: float
    min_separation_m: float
    collisions: int


def reform_metrics(
    result: SimResult, transition: Transition, tolerance: float = TOLERANCE
) -> ReformMetrics:
    """Energy, reform time and separation of a flown transition.

    Parameters
    ----------
    result : SimResult
        The flight; drones in the order of ``transition``'s rows.
    transition : Transition
        The planned moves (their goals define the slots).
    tolerance : float
        Distance to its slot within which a drone counts as arrived [m].

    Returns
    -------
    ReformMetrics
    """
    t = result.time
    pos = result.positions
    off = np.linalg.norm(pos - transition.goals[None], axis=-1).max(axis=1)  # (T,)
    k0 = int(np.searchsorted(t, transition.start_time - 1e-9))
    outside = np.flatnonzero(off > tolerance)
    if outside.size and outside[-1] == t.size - 1:
        k1, reform = t.size - 1, math.nan
    else:
        k1 = max(int(outside[-1]) + 1 if outside.size else 0, k0)
        reform = float(t[k1] - transition.start_time)
    window = slice(k0, k1 + 1)
    rotor = energy.rotor_energy(t[window], result.rotor_thrusts[window], result.plant)
    kinetic = energy.kinetic_energy(result.states[window], result.plant)
    displacement = float(np.linalg.norm(pos[k1] - pos[k0], axis=-1).sum())
    total = float(rotor.sum())
    collide = 2.0 * max(q.drone_radius for q in result.plant)
    return ReformMetrics(
        kinetic_energy_j=float(kinetic.mean(axis=0).sum()),
        rotor_energy_j=total,
        energy_efficiency=displacement / total * 1e3 if total > 0 else math.nan,
        reform_time_s=reform,
        min_separation_m=float(separation.separation_over_time(pos).min(initial=np.inf)),
        collisions=separation.collision_count(pos, collide),
    )


@dataclass(frozen=True)
class Flight:
    """A flown transition: the run, its plan's separation and its metrics."""

    result: SimResult
    transition: Transition
    planned: Separation
    metrics: ReformMetrics


def fly_transition(
    transition: Transition,
    settle: float = SETTLE,
    tolerance: float = TOLERANCE,
    dt_log: float = 0.02,
    name: str = "reconfiguration",
) -> Flight:
    """Fly a transition with LQR-I on the nonlinear model and measure the reform.

    The drones start hovering at the transition's starts; the run lasts until
    ``settle`` seconds after the last planned arrival.

    Parameters
    ----------
    transition : Transition
        Moves of the surviving drones (see ``planning.trajectories``).
    settle : float
        Time allowed after the planned arrival [s].
    tolerance : float
        Reform tolerance [m] (:func:`reform_metrics`).
    dt_log : float
        Logging period [s].
    name : str
        Scenario name.

    Returns
    -------
    Flight
    """
    scenario = reconfiguration_scenario(
        transition.starts, transition.end_time + settle, name=name, dt_log=dt_log
    )
    result = run(scenario, planner=TrajectoryPlanner(transition))
    return Flight(
        result=result,
        transition=transition,
        planned=transition_separation(transition),
        metrics=reform_metrics(result, transition, tolerance),
    )
