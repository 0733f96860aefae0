"""The planner a scenario asks for when the caller gives none."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from formflight.planning.base import Planner
from formflight.planning.hierarchy import HierarchyPlanner, tree_from_drones
from formflight.planning.landing import landing_guidance
from formflight.planning.recovery import recovering_planner
from formflight.planning.waypoints import WaypointPlanner

if TYPE_CHECKING:  # io is above planning: only the type is needed here
    from formflight.io.scenario import Scenario


def default_planner(scenario: Scenario, controller: str | None = None) -> Planner:
    """The scenario's high-level controller: its formation tree, else the waypoint lists."""
    waypoints = WaypointPlanner(
        [d.waypoint_times for d in scenario.drones],
        [d.waypoint_setpoints for d in scenario.drones],
    )
    form = scenario.formation
    if form is None:
        return waypoints
    tree = tree_from_drones(scenario.drones, form.coupling)
    start = np.array([[*d.initial_position, d.initial_yaw] for d in scenario.drones])
    leader_planner: object = waypoints
    if scenario.landing is not None and scenario.deck is not None:
        leader_planner = landing_guidance(scenario, tree.root, controller)
    hierarchy = HierarchyPlanner(
        tree,
        leader_planner,
        start,
        scenario.simulation.dt_planner,
        form.max_speed,
        form.safe_distance,
    )
    if scenario.failure_detection is None:
        return hierarchy
    return recovering_planner(scenario, hierarchy)
