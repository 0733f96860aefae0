"""Metrics of a run: step response, separation and collisions, energy, and a summary."""

from formflight.metrics.energy import (
    distance_travelled,
    energy_efficiency,
    kinetic_energy,
    rotor_energy,
    rotor_power,
)
from formflight.metrics.separation import collision_count, separation_over_time
from formflight.metrics.step import StepMetrics, step_metrics
from formflight.metrics.summary import DroneMetrics, Metrics, SwarmMetrics, summarize

__all__ = [
    "DroneMetrics",
    "Metrics",
    "StepMetrics",
    "SwarmMetrics",
    "collision_count",
    "distance_travelled",
    "energy_efficiency",
    "kinetic_energy",
    "rotor_energy",
    "rotor_power",
    "separation_over_time",
    "step_metrics",
    "summarize",
]
