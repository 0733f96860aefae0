"""Every metric of a run, per drone and for the swarm, with a JSON-ready view."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from formflight.io.scenario import scenario_of
from formflight.metrics import energy, separation
from formflight.metrics.communication import LinkMetrics, link_metrics
from formflight.metrics.failure import FailureMetrics, failure_metrics, has_failure
from formflight.metrics.jsonable import json_ready
from formflight.metrics.landing import LandingMetrics, landing_metrics
from formflight.metrics.step import StepMetrics, step_metrics
from formflight.result import CRASHED, DIVERGED, LANDED, STATUS_NAMES, SimResult

if TYPE_CHECKING:
    from formflight.dynamics.params import QuadParams
    from formflight.io.scenario import Scenario


@dataclass(frozen=True)
class DroneMetrics:
    """Metrics of one drone; NaN where undefined (no step, never settled, no touchdown)."""

    id: str
    status: str
    settling_time_s: float
    rise_time_s: float
    overshoot_pct: float
    rms_error_m: float
    final_error_m: float
    distance_m: float
    mean_kinetic_energy_j: float
    max_kinetic_energy_j: float
    rotor_energy_j: float
    energy_efficiency_m_per_kj: float
    touchdown_speed_mps: float

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON, NaN and inf as None."""
        return json_ready(self)


@dataclass(frozen=True)
class SwarmMetrics:
    """Metrics of the whole swarm; see ``docs/metrics.md`` for each definition."""

    n_drones: int
    settling_time_s: float
    mean_settling_time_s: float
    max_overshoot_pct: float
    rms_error_m: float
    max_final_error_m: float
    min_separation_m: float
    collisions: int
    collision_distance_m: float
    distance_m: float
    rotor_energy_j: float
    energy_efficiency_m_per_kj: float
    mean_kinetic_energy_j: float
    landed: int
    crashed: int

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON, NaN and inf as None."""
        return json_ready(self)


@dataclass(frozen=True)
class Metrics:
    """Swarm and per-drone metrics of one run; ``failure`` only for a run with an engine
    failure, ``links`` only for one whose links are not perfect."""

    swarm: SwarmMetrics
    drones: tuple[DroneMetrics, ...]
    failure: FailureMetrics | None = None
    landing: LandingMetrics | None = None
    links: LinkMetrics | None = None

    def to_dict(self) -> dict[str, Any]:
        """``{"swarm": {...}, "drones": [{...}, ...]}`` for JSON, NaN and inf as None.

        Failure metrics, where there are any, are swarm fields.
        """
        swarm = self.swarm.to_dict()
        if self.failure is not None:
            swarm |= self.failure.to_dict()
        if self.landing is not None:
            swarm |= self.landing.to_dict()
        if self.links is not None:
            swarm |= self.links.to_dict()
        return {"swarm": swarm, "drones": [d.to_dict() for d in self.drones]}


def summarize(result: SimResult, collision_distance: float | None = None) -> Metrics:
    """Compute every per-drone and swarm metric of a run.

    Parameters
    ----------
    result : SimResult
        The run; its ``settling_band`` sets the settling band.
    collision_distance : float, optional
        Centre distance below which two drones collide [m]. Default: the
        scenario's ``[metrics] collision_distance``, else twice the largest
        ``drone_radius`` of the plants.

    Returns
    -------
    Metrics
        ``.swarm`` and ``.drones`` (in the order of ``result.drone_ids``).

    Examples
    --------
    >>> import formflight
    >>> scenario = formflight.load_scenario("step-response").replace(duration=4.0)
    >>> result = formflight.run(scenario)
    >>> metrics = formflight.summarize(result)
    >>> metrics.drones[0].id, metrics.swarm.collisions
    ('d0', 0)
    >>> round(metrics.swarm.settling_time_s, 2)  # from the setpoint step at t = 1 s
    2.58
    >>> formflight.summarize(result, collision_distance=1.0).swarm.collision_distance_m
    1.0
    """
    scenario = scenario_of(result)
    collision_distance = collision_distance_of(scenario, collision_distance, result.plant)
    t = result.time
    pos = result.positions
    err = np.linalg.norm(pos - result.position_setpoints, axis=-1)  # (T, N)
    step = step_metrics(
        t, pos, result.position_setpoints, result.settling_band, step_time=result.step_time
    )
    distance = energy.distance_travelled(pos)
    kinetic = energy.kinetic_energy(result.states, result.plant)
    rotor = energy.rotor_energy(t, result.rotor_thrusts, result.plant)
    efficiency = energy.energy_efficiency(pos, rotor)
    status = np.asarray(result.status)
    drones = drone_metrics(
        result,
        step,
        rms_error=np.sqrt(np.mean(err**2, axis=0)),
        final_error=err[-1],
        distance=distance,
        mean_kinetic_energy=kinetic.mean(axis=0),
        max_kinetic_energy=kinetic.max(axis=0),
        rotor_energy=rotor,
        energy_efficiency=efficiency,
    )

    settling, mean_settling = _swarm_settling(step)
    total_energy = float(rotor.sum())
    displacement = float(np.linalg.norm(pos[-1] - pos[0], axis=-1).sum())
    swarm_efficiency = displacement / total_energy * 1e3 if total_energy > 0 else math.nan
    swarm = SwarmMetrics(
        n_drones=result.n_drones,
        settling_time_s=settling,
        mean_settling_time_s=mean_settling,
        max_overshoot_pct=_nanmax(np.asarray(step.overshoot_pct)),
        rms_error_m=float(np.sqrt(np.mean(err**2))),
        max_final_error_m=float(err[-1].max()),
        min_separation_m=float(separation.separation_over_time(pos).min(initial=np.inf)),
        collisions=separation.collision_count(pos, collision_distance),
        collision_distance_m=float(collision_distance),
        distance_m=float(distance.sum()),
        rotor_energy_j=total_energy,
        energy_efficiency_m_per_kj=swarm_efficiency,
        mean_kinetic_energy_j=float(kinetic.mean()),
        landed=int(np.sum(status == LANDED)),
        crashed=int(np.sum((status == CRASHED) | (status == DIVERGED))),
    )
    failure = failure_metrics(result, collision_distance) if has_failure(result) else None
    landing = None
    if scenario is not None and scenario.deck is not None:
        pads = [d.pad for d in scenario.drones]
        if all(p is not None for p in pads):
            landing = landing_metrics(result, np.array(pads))
    return Metrics(
        swarm=swarm, drones=drones, failure=failure, landing=landing, links=link_metrics(result)
    )


def drone_metrics(
    result: SimResult,
    step: StepMetrics,
    *,
    rms_error: np.ndarray,
    final_error: np.ndarray,
    distance: np.ndarray,
    mean_kinetic_energy: np.ndarray,
    max_kinetic_energy: np.ndarray,
    rotor_energy: np.ndarray,
    energy_efficiency: np.ndarray,
) -> tuple[DroneMetrics, ...]:
    """The per-drone table: ``DroneMetrics`` of each drone, in the order of ``result.drone_ids``.

    Parameters
    ----------
    result : SimResult
        The run: ids, status and touchdown speeds (its logs are not read).
    step : StepMetrics
        The step response, ``(N,)`` fields.
    rms_error, final_error, distance : ndarray (N,)
        Tracking errors [m] and path length [m].
    mean_kinetic_energy, max_kinetic_energy, rotor_energy : ndarray (N,)
        [J].
    energy_efficiency : ndarray (N,)
        [m/kJ].
    """
    columns = {
        "settling_time_s": step.settling_time_s,
        "rise_time_s": step.rise_time_s,
        "overshoot_pct": step.overshoot_pct,
        "rms_error_m": rms_error,
        "final_error_m": final_error,
        "distance_m": distance,
        "mean_kinetic_energy_j": mean_kinetic_energy,
        "max_kinetic_energy_j": max_kinetic_energy,
        "rotor_energy_j": rotor_energy,
        "energy_efficiency_m_per_kj": energy_efficiency,
        "touchdown_speed_mps": result.touchdown_speed,
    }
    rows = {key: np.asarray(value, dtype=float).tolist() for key, value in columns.items()}
    status = np.asarray(result.status)
    return tuple(
        DroneMetrics(
            id=drone_id,
            status=STATUS_NAMES[int(status[i])],
            **{key: rows[key][i] for key in rows},
        )
        for i, drone_id in enumerate(result.drone_ids)
    )


def collision_distance_of(
    scenario: Scenario | None,
    collision_distance: float | None = None,
    plants: Sequence[QuadParams] | None = None,
) -> float:
    """The collision distance a summary uses [m]: the one given, else the scenario's
    ``[metrics] collision_distance``, else twice the largest ``drone_radius`` of the plants
    (``plants``, default the scenario's drones')."""
    if collision_distance is None and scenario is not None:
        collision_distance = scenario.metrics.collision_distance
    if collision_distance is None:
        if plants is None:
            assert scenario is not None, "no plants to take the drones' radius from"
            plants = [d.plant for d in scenario.drones]
        collision_distance = 2.0 * max(q.drone_radius for q in plants)
    return float(collision_distance)


def _swarm_settling(step: StepMetrics) -> tuple[float, float]:
    """Swarm settling time and mean per-drone settling time over the drones with a step [s].

    The swarm settles when its last drone does, counted from the first step of
    any drone; NaN (both) if no drone has a step or one of them never settles.
    """
    step_time = np.asarray(step.step_time_s, dtype=float)
    has_step = np.isfinite(step_time)
    settled_at = np.asarray(step.settled_at_s, dtype=float)[has_step]
    if not has_step.any() or not np.isfinite(settled_at).all():
        return math.nan, math.nan
    settling = float(settled_at.max() - step_time[has_step].min())
    mean = float(np.asarray(step.settling_time_s, dtype=float)[has_step].mean())
    return settling, mean


def _nanmax(values: np.ndarray) -> float:
    """Largest non-NaN value; NaN if there is none."""
    finite = values[~np.isnan(values)]
    return float(finite.max()) if finite.size else math.nan
