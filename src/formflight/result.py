"""The result of one simulation run: ``SimResult``, its ``Event`` records and status codes.

The bottom of the package: reading a result needs neither the simulator nor
the scenario loader (``io.scenario.scenario_of`` turns the text a result
carries back into a scenario). The compiled loop reads the status codes from
here; numba freezes them as constants when it compiles.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from formflight.dynamics import layout as L

if TYPE_CHECKING:  # only the type: the plant parameters are data the result carries
    from formflight.dynamics.params import QuadParams

# A drone's final status (``SimResult.status``). A FALLING drone's attitude ran
# away: the flight controller's failsafe cut its motors, and it falls as a point
# mass under gravity and wind until it hits.
FLYING, LANDED, CRASHED, DIVERGED, FALLING = 0, 1, 2, 3, 4
STATUS_NAMES = ("flying", "landed", "crashed", "diverged", "falling")


@dataclass(frozen=True)
class Event:
    """Something that happened in a run.

    Attributes
    ----------
    time : float
        When [s].
    kind : str
        ``rotor_failure``, ``wind``, ``touchdown``, ``crash``, ``divergence`` or
        ``motor_cut`` (the failsafe stopped a drone whose attitude ran away).
    drone : int
        Index of the drone it concerns, -1 for none or several.
    detail : str
        Human-readable particulars (rotor number, force, speed).
    """

    time: float
    kind: str
    drone: int
    detail: str


@dataclass(frozen=True)
class SimResult:
    """Logged trajectories and outcome of a run; arrays are ``(time, drone, ...)``.

    Attributes
    ----------
    time : ndarray (T,)
        Sample times [s], every ``dt_log``, from 0 to the duration.
    states : ndarray (T, N, 12)
        States of eq. (7) at each sample.
    setpoints : ndarray (T, N, 4)
        ``[x, y, z, yaw]`` setpoints in force [m, rad].
    inputs : ndarray (T, N, 4)
        Applied ``[T, Mx, My, Mz]`` (after saturation and rotor health) for
        the control period that starts at each sample [N, N m].
    rotor_thrusts : ndarray (T, N, 4)
        Delivered rotor thrusts [N].
    drone_ids : tuple of str
        Name of each drone.
    plant : tuple of QuadParams
        Each drone's plant parameters (with any mismatch).
    status : ndarray (N,) of int
        Final status code (``FLYING`` ... ``FALLING`` above; ``STATUS_NAMES`` names them).
    touchdown_time, touchdown_speed : ndarray (N,)
        Time [s] and closing speed normal to the surface, relative to it [m/s],
        of each drone's contact with the ground or the deck; NaN where it had none.
    events : tuple of Event
        Scheduled and detected events, in time order.
    scenario_name, scenario_text : str
        The scenario run, and its full TOML text.
    controller : str
        Name of the low-level controller.
    seed : int
    settling_band : float
        Relative band for settling time (0.02 is 2 %).
    version : str
        formflight version that made the result.
    case : str
        The scenario case run (``"nominal"`` unless a ``[cases.NAME]`` was picked).
    step_time : float or None
        Time from which step metrics are measured (``[metrics] step_time``);
        None for each drone's last setpoint change.
    """

    time: np.ndarray
    states: np.ndarray
    setpoints: np.ndarray
    inputs: np.ndarray
    rotor_thrusts: np.ndarray
    drone_ids: tuple[str, ...]
    plant: tuple[QuadParams, ...]
    status: np.ndarray
    touchdown_time: np.ndarray
    touchdown_speed: np.ndarray
    events: tuple[Event, ...]
    scenario_name: str
    scenario_text: str
    controller: str
    seed: int
    settling_band: float
    version: str
    case: str = "nominal"
    step_time: float | None = None
    touchdown_horizontal_speed: np.ndarray | None = None
    """(N,) horizontal speed relative to the surface at contact [m/s]; NaN where none."""
    touchdown_position: np.ndarray | None = None
    """(N, 2) where each drone touched: relative to the deck centre on the deck, else
    world x, y [m]; NaN where none."""
    on_deck: np.ndarray | None = None
    """(N,) bool: the drone came down on the deck."""

    @property
    def n_drones(self) -> int:
        """Number of drones N."""
        return self.states.shape[1]

    @property
    def positions(self) -> np.ndarray:
        """World positions ``(T, N, 3)`` [m], a view."""
        return L.pos(self.states)

    @property
    def position_setpoints(self) -> np.ndarray:
        """Position setpoints ``(T, N, 3)`` [m], a view."""
        return self.setpoints[..., L.SP_X : L.SP_Z + 1]
