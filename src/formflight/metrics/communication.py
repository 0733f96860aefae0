"""What the links did in a run, and how far the formation kept its shape."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from formflight.io.scenario import scenario_of
from formflight.metrics.jsonable import json_ready
from formflight.result import SimResult

# Events after which the tree is no longer the scenario's: the shape error stops there.
_REFORMS = ("failure_detected", "radio_lost", "rotor_failure", "radio_failure")


@dataclass(frozen=True)
class LinkMetrics:
    """Packet counts, the age of the data acted on, and the formation's shape error.

    Attributes
    ----------
    messages_sent, messages_delivered, messages_lost, messages_late : int
        Per link listening (``result.LinkStats``).
    delivery_ratio : float
        Delivered over delivered plus lost.
    data_age_mean_s, data_age_p95_s, data_age_max_s : float
        Age of the parent packets the followers acted on [s].
    formation_error_m : float
        RMS over logged samples and followers of the distance between each follower
        and its parent's position plus its offset [m], up to the first failure or
        radio event (NaN without a formation).
    """

    messages_sent: int
    messages_delivered: int
    messages_lost: int
    messages_late: int
    delivery_ratio: float
    data_age_mean_s: float
    data_age_p95_s: float
    data_age_max_s: float
    formation_error_m: float

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON, NaN as None."""
        return json_ready(self)


def formation_error(result: SimResult) -> float:
    """RMS shape error of the scenario's tree [m] (``LinkMetrics.formation_error_m``)."""
    scenario = scenario_of(result)
    if scenario is None or scenario.formation is None:
        return math.nan
    ids = [d.id for d in scenario.drones]
    child = [i for i, d in enumerate(scenario.drones) if d.parent is not None]
    if not child:
        return math.nan
    parent = [ids.index(scenario.drones[i].parent) for i in child]  # type: ignore[arg-type]
    offset = np.array([scenario.drones[i].offset for i in child])
    stops = [e.time for e in result.events if e.kind in _REFORMS]
    until = min(stops, default=math.inf)
    keep = result.time < until
    pos = result.positions[keep]
    gap = pos[:, child] - pos[:, parent] - offset
    return float(np.sqrt(np.mean(np.sum(gap * gap, axis=-1)))) if gap.size else math.nan


def link_metrics(result: SimResult) -> LinkMetrics | None:
    """The run's link metrics; None for a run with perfect links."""
    s = result.links
    if s is None:
        return None
    arrived_or_lost = s.delivered + s.lost
    return LinkMetrics(
        messages_sent=s.sent,
        messages_delivered=s.delivered,
        messages_lost=s.lost,
        messages_late=s.late,
        delivery_ratio=s.delivered / arrived_or_lost if arrived_or_lost else math.nan,
        data_age_mean_s=s.age_mean_s,
        data_age_p95_s=s.age_p95_s,
        data_age_max_s=s.age_max_s,
        formation_error_m=formation_error(result),
    )
