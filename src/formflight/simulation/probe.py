"""The one-drone probe runs with which the landing guidance identifies its closed loop."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from formflight.io.scenario import Scenario
from formflight.io.schema import MetricsSpec, MismatchSpec, NoiseSpec
from formflight.planning.landing import PROBE_HOVER


def probe_scenario(scenario: Scenario, duration: float) -> Scenario:
    """One nominal drone of the scenario's plant and controller, hovering clear of everything.

    Parameters
    ----------
    scenario : Scenario
        The scenario whose first drone's plant, controller and rates are probed.
    duration : float
        Flight time [s], rounded up to whole planner periods.

    Returns
    -------
    Scenario
        The drone alone at ``PROBE_HOVER``, without formation, deck, landing,
        rotor or radio failures, wind, noise or plant mismatch.
    """
    d = dataclasses.replace(
        scenario.drones[0], initial_position=np.array(PROBE_HOVER), initial_yaw=0.0,
        parent=None, offset=None, pad=None, waypoint_times=np.zeros(1),
        waypoint_setpoints=np.array([[*PROBE_HOVER, 0.0]]),
    )  # fmt: skip
    step = scenario.simulation.dt_planner
    return scenario.replace(
        drones=(d,),
        formation=None,
        deck=None,
        landing=None,
        failure_detection=None,
        rotor_failures=(),
        radio_failures=(),
        winds=(),
        noise=NoiseSpec(),
        mismatch=MismatchSpec(),
        metrics=MetricsSpec(),
        duration=math.ceil(duration / step) * step,
    )
