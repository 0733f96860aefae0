"""High-level control: planners that turn shared information into setpoints."""

from formflight.planning.assignment import assign
from formflight.planning.base import Inbox, Planner
from formflight.planning.hierarchy import (
    Formation,
    FormationTree,
    HierarchyPlanner,
    tree_from_formation,
    tree_from_ids,
)
from formflight.planning.tps import fit_tps, match_tps
from formflight.planning.waypoints import WaypointPlanner

__all__ = [
    "Formation",
    "FormationTree",
    "HierarchyPlanner",
    "Inbox",
    "Planner",
    "WaypointPlanner",
    "assign",
    "fit_tps",
    "match_tps",
    "tree_from_formation",
    "tree_from_ids",
]
