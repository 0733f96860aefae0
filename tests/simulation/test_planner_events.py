"""A planner's own events (its decisions) reach ``SimResult.events``, in time order."""

from __future__ import annotations

import numpy as np

from formflight.dynamics import layout as L
from formflight.planning.base import Inbox, PlannerBase
from formflight.result import Event
from formflight.simulation import run
from tests.conftest import make_scenario

DRONE = """
[[drones.list]]
id = "a"
initial_position = [0.0, 0.0, 5.0]

[[events]]
type = "rotor_failure"
time = 0.5
drone = "a"
rotor = 2
"""


class Noting(PlannerBase):
    """Holds every drone where it is and notes one decision at 0.3 s and one at 0.7 s."""

    def __init__(self) -> None:
        self.events: list[Event] = []

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        if abs(inbox.time - 0.3) < 1e-9 or abs(inbox.time - 0.7) < 1e-9:
            self.events.append(Event(inbox.time, "decision", 0, f"at {inbox.time:.1f} s"))
        sp = np.zeros((inbox.own_state.shape[0], 4))
        sp[:, :3] = L.pos(inbox.own_state)
        return sp


def test_planner_events_are_merged_in_time_order() -> None:
    result = run(make_scenario(DRONE, duration=1.0, on_divergence="crash"), planner=Noting())
    kinds = [(round(e.time, 6), e.kind) for e in result.events if e.time <= 0.7 + 1e-9]
    assert kinds == [(0.3, "decision"), (0.5, "rotor_failure"), (0.7, "decision")]
