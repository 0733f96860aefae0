"""The high-level controller (planner) interface.

A planner runs at the planner rate and returns each drone's setpoint. It sees
only what each drone would have: its ``Inbox``, one row per drone, filled by
the simulator from that drone's own state and the messages it received.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class Inbox:
    """What every drone knows at a planner tick, one row per drone.

    Attributes
    ----------
    time : float
        Planner tick time [s].
    own_state : ndarray (N, 12)
        Each drone's own state estimate, eq. (7).
    """

    time: float
    own_state: np.ndarray


class Planner(Protocol):
    """A high-level controller: inbox in, setpoints out."""

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        """Setpoints ``(N, 4)`` ``[x, y, z, yaw]`` [m, rad] for the next planner period."""
        ...
