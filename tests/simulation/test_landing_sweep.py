"""The landing sweep: what one point changes, and where the documented landing holds and breaks."""

from __future__ import annotations

import dataclasses

import pytest

from formflight.errors import ScenarioError
from formflight.io.scenario import load_scenario
from formflight.studies.landing_sweep import FIELDS, TRAVEL_MARGIN, landing_sweep, sweep_point


@pytest.fixture(scope="module")
def base():
    return load_scenario("moving-platform-landing")


@pytest.mark.parametrize(
    ("plant", "speed", "heave"), [("linear", 0.0, 0.0), ("nonlinear", 4.2, 0.45)]
)
def test_a_point_changes_only_the_decks_speed_and_heave_the_travel_speed_and_the_plant(
    base, plant: str, speed: float, heave: float
) -> None:
    sc = sweep_point(base, plant, speed, heave)
    assert sc.deck is not None and base.deck is not None
    assert sc.deck == dataclasses.replace(base.deck, velocity=(speed, 0.0), heave_amplitude=heave)
    assert sc.simulation.plant == plant
    assert sc.simulation.model_copy(update={"plant": base.simulation.plant}) == base.simulation
    # The setpoints may travel TRAVEL_MARGIN faster than the deck, never slower
    # than the scenario's own limit.
    assert sc.formation is not None and base.formation is not None
    want = max(base.formation.max_speed, speed + TRAVEL_MARGIN)
    assert sc.formation.max_speed == want
    assert sc.formation.model_copy(update={"max_speed": base.formation.max_speed}) == base.formation
    # And nothing else: put those three back and it is the scenario itself.
    undone = sc.replace(deck=base.deck, formation=base.formation, simulation=base.simulation)
    assert undone.to_toml() == base.to_toml()


def test_a_scenario_without_a_deck_cannot_be_swept() -> None:
    with pytest.raises(ScenarioError, match="the sweep needs"):
        sweep_point(load_scenario("hierarchical-formation"), "linear", 1.0, 0.0)


def test_the_landing_holds_at_5_mps_and_breaks_at_8_mps_on_the_linear_plant() -> None:
    # docs/landing.md, "Where it breaks": with 0.5 m of heave the linear plant
    # lands all ten at a 5 m/s deck and none at 8 m/s (the followers, held back
    # at the start and no faster than their targets' travel limit, never close up).
    rows = landing_sweep(speeds=(5.0, 8.0), heaves=(0.5,), plants=("linear",), processes=1)
    assert [(r["plant"], r["deck_speed_mps"], r["heave_m"]) for r in rows] == [
        ("linear", 5.0, 0.5),
        ("linear", 8.0, 0.5),
    ]
    assert all(set(r) == {"plant", "deck_speed_mps", "heave_m", *FIELDS} for r in rows)
    lands, breaks = rows
    assert lands["landed"] == 10 and lands["collisions"] == 0
    # The descent ends at [landing] touchdown_speed = 0.1 m/s relative to the
    # deck; what the loop leaves of a 0.5 m heave at 0.3 Hz, under 5 % of it in
    # position (tests/planning/test_landing.py), is 0.05 * 0.5 * 2 pi 0.3 =
    # 0.047 m/s; the landing error within issue 4's 0.1 m.
    assert lands["max_touchdown_speed_mps"] == pytest.approx(0.1, abs=0.047)
    assert lands["max_landing_error_m"] <= 0.1
    assert lands["landing_time_s"] <= load_scenario("moving-platform-landing").duration
    # None came down, so there is no touchdown to measure (null in JSON).
    assert breaks["landed"] == 0 and breaks["collisions"] == 0
    assert breaks["max_touchdown_speed_mps"] is None and breaks["landing_time_s"] is None
