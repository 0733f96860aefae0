"""Landing guidance on a moving deck against closed forms and the loop's own responses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formflight.dynamics import layout as L
from formflight.dynamics.deck import Deck
from formflight.errors import ScenarioError
from formflight.io.scenario import load_scenario, scenario_from_dict
from formflight.io.schema import LandingSpec
from formflight.planning.landing import (
    LoopResponse,
    _Probe,
    compensated_pad,
    descent_height,
    identify_response,
)
from formflight.result import LANDED
from formflight.simulation import run
from formflight.simulation.probe import probe_scenario
from formflight.simulation.run import probe_simulator
from tests.conftest import Tables, scenario_tables

SPEC = LandingSpec(approach_height=1.5, descent_time_constant=1.5, touchdown_speed=0.1)


def test_descent_is_exponential_then_constant_speed_then_stops_below_the_deck() -> None:
    h0, tau, v = 1.5, 1.5, 0.1
    knee_time = tau * math.log(h0 / (v * tau))
    assert descent_height(SPEC, -1.0) == h0
    assert descent_height(SPEC, 0.0) == h0
    for s in np.linspace(0.0, knee_time, 7):
        assert descent_height(SPEC, s) == pytest.approx(h0 * math.exp(-s / tau))
    # Continuous at the knee, then falling at the touchdown speed.
    assert descent_height(SPEC, knee_time + 1e-9) == pytest.approx(v * tau, abs=1e-9)
    assert descent_height(SPEC, knee_time + 1.0) == pytest.approx(v * tau - v)
    assert descent_height(SPEC, knee_time + 100.0) == -SPEC.overshoot


def test_with_an_ideal_loop_the_compensated_target_is_the_deck_itself() -> None:
    deck = Deck(velocity=(1.3, 0.2), heave_amplitude=0.2, sway_amplitude=0.1, sway_phase=0.3)
    ideal = LoopResponse(lag_xy=0.0, lag_z=0.0, gain_y=complex(1.0), gain_z=complex(1.0))
    for t in (0.0, 1.7, 9.3):
        np.testing.assert_allclose(compensated_pad(deck, ideal, t), deck.state(t)[:3], atol=1e-12)


@pytest.fixture(scope="module")
def landing_scenario():
    return load_scenario("moving-platform-landing")


def test_identified_ramp_lag_is_the_step_response_deficit(landing_scenario) -> None:
    # For a loop of unit DC gain the steady lag behind a ramp equals the area
    # between 1 and its unit step response (the final value theorem on
    # (1 - G(s)) / s^2): an independent route to the lag.
    deck = landing_scenario.deck
    response = identify_response(probe_simulator(landing_scenario), deck)
    hover = np.array([0.0, 0.0, 5.0, 0.0])
    for axis, lag in ((L.SP_X, response.lag_xy), (L.SP_Z, response.lag_z)):

        def step(t: float, axis: int = axis) -> np.ndarray:
            sp = hover.copy()
            sp[axis] += 1.0
            return sp

        res = run(probe_scenario(landing_scenario, 12.0), planner=_Probe(step))
        y = res.positions[:, 0, axis] - hover[axis]
        deficit = np.trapezoid(1.0 - y, res.time)
        # A ramp held over each planner period trails the ramp by half a period more.
        hold = 0.5 * landing_scenario.simulation.dt_planner
        assert lag == pytest.approx(deficit + hold, rel=0.005)


def test_the_inverted_response_makes_the_loop_follow_the_heave(landing_scenario) -> None:
    deck = landing_scenario.deck
    response = identify_response(probe_simulator(landing_scenario), deck)
    w = 2.0 * math.pi * deck.heave_frequency
    hover = np.array([0.0, 0.0, 5.0, 0.0])

    def plain(t: float) -> np.ndarray:
        return hover + [0.0, 0.0, deck.heave_amplitude * math.sin(w * t), 0.0]

    def compensated(t: float) -> np.ndarray:
        return hover + [0.0, 0.0, compensated_pad(deck, response, t)[2] - deck.position[2], 0.0]

    errors = []
    for f in (plain, compensated):
        res = run(probe_scenario(landing_scenario, 20.0), planner=_Probe(f))
        tail = res.time > 10.0
        wanted = deck.heave_amplitude * np.sin(w * res.time[tail])
        errors.append(np.abs(res.positions[tail, 0, 2] - 5.0 - wanted).max())
    assert errors[1] < 0.05 * deck.heave_amplitude < errors[0]


def _one_drone(speed: float, heave: float) -> Tables:
    """One drone on the ground with its pad at the centre of a deck 4 m ahead, to land on."""
    pad_drone = {"id": "a", "pad": [0.0, 0.0], "initial_position": [0.0, 0.0, 0.0]}
    extra = {
        "deck": {
            "position": [4.0, 0.0, 0.5],
            "velocity": [speed, 0.0],
            "heave": {"amplitude": heave, "frequency": 0.3},
        },
        "landing": {},
        "formation": {"coupling": "loose", "max_speed": 2.5},
    }
    return scenario_tables([pad_drone], duration=20.0, plant="linear", extra=extra)


@pytest.mark.parametrize(("speed", "heave"), [(0.0, 0.0), (1.0, 0.15)])
def test_a_single_drone_lands_softly_on_its_pad(speed: float, heave: float) -> None:
    sc = scenario_from_dict(_one_drone(speed, heave), source="<test>")
    res = run(sc)
    assert res.status[0] == LANDED and bool(res.on_deck[0])
    assert res.touchdown_position is not None and res.touchdown_horizontal_speed is not None
    assert np.linalg.norm(res.touchdown_position[0]) < 0.05  # the pad is the deck's centre
    # The descent ends at the touchdown speed of the [landing] defaults,
    # 0.1 m/s relative to the deck, straight down. What the loop leaves of the
    # deck's motion: the ramp's lag is led exactly, and the heave's residual is
    # under 5 % of its amplitude (test above), 0.05 * 0.15 m * 2 pi 0.3 Hz =
    # 0.014 m/s in speed; so each part within 0.015 m/s.
    assert sc.landing is not None and sc.landing.touchdown_speed == 0.1
    assert res.touchdown_speed[0] == pytest.approx(0.1, abs=0.015)
    assert res.touchdown_horizontal_speed[0] <= 0.015


@pytest.mark.parametrize(
    ("pad", "message"),
    [
        ([0.0, 2.5], "lies off the"),
        (None, "pad: missing"),
    ],
)
def test_pads_are_checked(pad: list[float] | None, message: str) -> None:
    tables = _one_drone(1.0, 0.0)
    (drone,) = tables["drones"]["list"]
    if pad is None:
        del drone["pad"]
    else:
        drone["pad"] = pad
    with pytest.raises(ScenarioError, match=message):
        scenario_from_dict(tables, source="<test>")


def test_a_follower_offset_must_match_the_pads() -> None:
    tables = _one_drone(1.0, 0.0)
    follower = {
        "id": "b",
        "parent": "a",
        "offset": [-1.0, 0.0, 0.0],
        "pad": [-1.5, 0.0],
        "initial_position": [-1.5, 0.0, 0.0],
    }
    tables["drones"]["list"].append(follower)
    with pytest.raises(ScenarioError, match=r"drones.list\[1\].offset"):
        scenario_from_dict(tables, source="<test>")
