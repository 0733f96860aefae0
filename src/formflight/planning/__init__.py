"""High-level control: planners that turn shared information into setpoints."""

from formflight.planning.base import Inbox, Planner
from formflight.planning.waypoints import WaypointPlanner

__all__ = ["Inbox", "Planner", "WaypointPlanner"]
