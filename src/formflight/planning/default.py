"""The planner a scenario asks for when the caller gives none."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from formflight.errors import InvalidArgumentError
from formflight.planning.base import Planner
from formflight.planning.hierarchy import HierarchyPlanner, tree_from_drones
from formflight.planning.landing import Simulate, landing_guidance
from formflight.planning.radio import ContactRules
from formflight.planning.recovery import recovering_planner
from formflight.planning.waypoints import WaypointPlanner

if TYPE_CHECKING:  # io is above planning: only the type is needed here
    from formflight.io.scenario import Scenario


def default_planner(scenario: Scenario, simulate: Simulate | None = None) -> Planner:
    """The scenario's high-level controller: its formation tree, else the waypoint lists.

    Parameters
    ----------
    scenario : Scenario
    simulate : callable, optional
        Flies the landing guidance's identification probes
        (``planning.landing.Simulate``); needed only by a scenario with
        ``[landing]`` and ``[deck]``. ``simulation.run`` passes
        ``simulation.run.probe_simulator(scenario, controller)``.

    Returns
    -------
    Planner
    """
    waypoints = WaypointPlanner(
        [d.waypoint_times for d in scenario.drones],
        [d.waypoint_setpoints for d in scenario.drones],
    )
    form = scenario.formation
    if form is None:
        return waypoints
    tree = tree_from_drones(scenario.drones, form.coupling)
    start = np.array([[*d.initial_position, d.initial_yaw] for d in scenario.drones])
    leader_planner: Planner = waypoints
    if scenario.landing is not None and scenario.deck is not None:
        if simulate is None:
            raise InvalidArgumentError(
                "default_planner: simulate: the scenario lands on a deck, and its guidance "
                "identifies the loop by simulation; pass simulation.run.probe_simulator(...)"
            )
        leader_planner = landing_guidance(scenario, tree.root, simulate)
    rules = ContactRules.of(scenario.communication)
    hierarchy = HierarchyPlanner(
        tree,
        leader_planner,
        start,
        scenario.simulation.dt_planner,
        form.max_speed,
        form.safe_distance,
        rules,
    )
    if scenario.failure_detection is None:
        return hierarchy
    return recovering_planner(scenario, hierarchy)
