"""Flying a reconfiguration: scenario, setpoints on the plan, separation kept, reform measured."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formflight.metrics import energy
from formflight.planning import shapes
from formflight.planning.assignment import assign
from formflight.planning.trajectories import plan_transition
from formflight.studies.reconfiguration import (
    TOLERANCE,
    fly_transition,
    reconfiguration_scenario,
)


@pytest.fixture(scope="module", params=["synchronized min_jerk", "own-speed linear"])
def flight(request: pytest.FixtureRequest):
    """A 3x3 grid that lost two drones, flown to its 7-node grid by CAPT."""
    grid = shapes.formation("grid", 9, 1.5, np.array([0.0, 0.0, 5.0]))
    survivors = np.delete(grid, [0, 4], axis=0)
    slots = shapes.formation("grid", 7, 1.5, survivors.mean(axis=0))
    slot = assign(survivors, slots, "capt")
    if request.param == "synchronized min_jerk":
        tr = plan_transition(survivors, slots[slot], 1.0, "min_jerk", True, start_time=0.5)
    else:  # each drone at its own limit, 0.6 to 1.2 m/s
        speeds = np.linspace(0.6, 1.2, 7)
        tr = plan_transition(survivors, slots[slot], speeds, "linear", False, start_time=0.5)
    return fly_transition(tr, settle=4.0, dt_log=0.01)


def test_scenario_is_a_leaderless_lqr_swarm_at_the_positions() -> None:
    p = np.array([[0.0, 0.0, 5.0], [1.5, 0.0, 5.0], [0.0, 1.5, 6.0]])
    sc = reconfiguration_scenario(p, 2.01)
    assert sc.n_drones == 3
    assert sc.formation is None
    assert sc.controller.type == "lqr"
    assert sc.simulation.plant == "nonlinear"
    assert sc.duration == pytest.approx(2.05)  # whole planner periods
    assert np.array([d.initial_position for d in sc.drones]) == pytest.approx(p)


def test_setpoints_follow_the_plan(flight) -> None:
    r, tr = flight.result, flight.transition
    # The planner runs every 50 ms; the setpoint logged at t is the plan at the last tick.
    ticks = np.floor(r.time / 0.05 + 1e-9) * 0.05
    assert r.position_setpoints == pytest.approx(tr.position(ticks), abs=1e-9)


def test_flown_separation_is_the_plan_less_the_tracking_error(flight) -> None:
    r = flight.result
    assert flight.planned.exact
    # The plan's separation bounds the setpoints' at every sample...
    sp = r.position_setpoints
    i, j = np.triu_indices(sp.shape[1], k=1)
    assert np.linalg.norm(sp[:, i] - sp[:, j], axis=-1).min() >= flight.planned.min_distance - 1e-9
    # ...and by the triangle inequality the drones are apart by it less twice the worst error.
    error = np.linalg.norm(r.positions - sp, axis=-1).max()
    assert flight.metrics.min_separation_m >= flight.planned.min_distance - 2 * error
    assert flight.metrics.collisions == 0


def test_reform_time_and_energy(flight) -> None:
    r, tr, m = flight.result, flight.transition, flight.metrics
    assert math.isfinite(m.reform_time_s)
    # Reformed for good at the reported time, not a sample earlier.
    k = np.searchsorted(r.time, tr.start_time + m.reform_time_s - 1e-9)
    off = np.linalg.norm(r.positions - tr.goals, axis=-1).max(axis=1)
    assert np.all(off[k:] <= TOLERANCE)
    assert off[k - 1] > TOLERANCE
    # Rotor energy over the window, recomputed from the logs.
    k0 = np.searchsorted(r.time, tr.start_time - 1e-9)
    window = slice(k0, k + 1)
    e = energy.rotor_energy(r.time[window], r.rotor_thrusts[window], r.plant).sum()
    assert m.rotor_energy_j == pytest.approx(e)
    moved = np.linalg.norm(r.positions[k] - r.positions[k0], axis=-1).sum()
    assert m.energy_efficiency == pytest.approx(moved / e * 1e3)
    assert m.kinetic_energy_j > 0
