"""Metrics of a landing on the deck (Publication III).

Computed after the run from the result alone: each drone's contact record
(closing speed normal to the deck and horizontal speed, both relative to the
deck; where on the deck it touched) and its pad in the scenario text.
Definitions (ours; docs/landing.md):

- **landed**: drones down on the deck with a closing speed within
  ``simulation.touchdown_speed_limit`` and a tilt within ``max_landing_tilt``;
- **touchdown speed**: the magnitude of the drone's velocity relative to the
  deck at contact, ``sqrt(normal^2 + horizontal^2)`` [m/s]; the normal and
  horizontal parts are reported too;
- **landing error**: horizontal distance from the contact point to the pad,
  both relative to the deck centre [m]; a drone that came down off the deck,
  or never, counts as NaN and makes the maxima NaN (null in JSON);
- **landing time**: the last drone's contact time [s] from the start of the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from formflight.metrics.jsonable import json_ready
from formflight.result import LANDED, SimResult


@dataclass(frozen=True)
class LandingMetrics:
    """Landing metrics, merged into ``metrics.swarm`` of the JSON view."""

    landed: int
    max_touchdown_speed_mps: float
    mean_touchdown_speed_mps: float
    max_touchdown_normal_speed_mps: float
    max_touchdown_horizontal_speed_mps: float
    max_landing_error_m: float
    mean_landing_error_m: float
    landing_time_s: float

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON, non-finite floats as None."""
        return json_ready(self)


def landing_errors(result: SimResult, pads: np.ndarray) -> np.ndarray:
    """Horizontal distance of each drone's contact point from its pad [m]; NaN off the deck."""
    on = np.asarray(result.on_deck, dtype=bool)
    where = np.asarray(result.touchdown_position, dtype=float)
    err = np.linalg.norm(where - pads, axis=1)
    return np.where(on, err, np.nan)


def landing_metrics(result: SimResult, pads: np.ndarray) -> LandingMetrics:
    """Landing metrics of a run on a deck; ``pads`` (N, 2) relative to the deck centre [m]."""
    normal = np.asarray(result.touchdown_speed, dtype=float)
    horizontal = np.asarray(result.touchdown_horizontal_speed, dtype=float)
    speed = np.hypot(normal, horizontal)
    error = landing_errors(result, pads)
    on = np.asarray(result.on_deck, dtype=bool)
    landed = on & (np.asarray(result.status) == LANDED)

    def worst(v: np.ndarray) -> float:
        return float(np.max(v)) if v.size else math.nan

    return LandingMetrics(
        landed=int(landed.sum()),
        max_touchdown_speed_mps=worst(speed),
        mean_touchdown_speed_mps=float(np.mean(speed)),
        max_touchdown_normal_speed_mps=worst(normal),
        max_touchdown_horizontal_speed_mps=worst(horizontal),
        max_landing_error_m=worst(error),
        mean_landing_error_m=float(np.mean(error)),
        landing_time_s=worst(np.asarray(result.touchdown_time, dtype=float)),
    )
