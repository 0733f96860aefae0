"""Scenario files: built-ins, layering, and one-line errors for bad input."""

from __future__ import annotations

import pytest

from formflight.dynamics.params import QuadParams
from formflight.errors import ScenarioError
from formflight.io.scenario import builtin_names, load_scenario, parse_scenario
from tests.conftest import scenario_text

DRONE = """
[[drones.list]]
id = "a"
initial_position = [0.0, 0.0, 5.0]
"""


def test_builtins_load_and_match_their_names() -> None:
    names = builtin_names()
    assert {"step-response", "waypoints"} <= set(names)
    for name in names:
        sc = load_scenario(name)
        assert sc.name == name
        assert sc.source == name


def test_step_response_is_the_issue_scenario() -> None:
    sc = load_scenario("step-response")
    (d,) = sc.drones
    assert list(d.initial_position) == [0.0, 0.0, 5.0]
    assert list(d.waypoint_times) == [0.0, 1.0]
    assert d.waypoint_setpoints[1, :3].tolist() == [1.0, 1.0, 6.0]
    assert sc.controller.type == "lqr"


def test_layered_defaults_then_per_drone() -> None:
    drones = """
    [drones.defaults]
    initial_position = [1.0, 2.0, 3.0]
    plant = { mass = 1.2, jx = 2.0e-3 }

    [[drones.list]]
    id = "a"

    [[drones.list]]
    id = "b"
    initial_position = [5.0, 5.0, 5.0]
    plant = { mass = 0.6 }
    """
    sc = parse_scenario(scenario_text(drones, extra="[vehicle]\nmass = 0.9\njz = 2.0e-3\n"))
    a, b = sc.drones
    assert sc.model == QuadParams(mass=0.9, jz=2.0e-3)
    assert a.plant == QuadParams(mass=1.2, jx=2.0e-3, jz=2.0e-3)
    assert b.plant == QuadParams(mass=0.6, jx=2.0e-3, jz=2.0e-3)
    assert list(a.initial_position) == [1.0, 2.0, 3.0]
    assert list(b.initial_position) == [5.0, 5.0, 5.0]


def test_no_waypoints_hold_the_start() -> None:
    sc = parse_scenario(scenario_text(DRONE))
    (d,) = sc.drones
    assert d.waypoint_setpoints.tolist() == [[0.0, 0.0, 5.0, 0.0]]


def _error(text: str) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, "bad.toml")
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("bad.toml: ")
    return msg


@pytest.mark.parametrize(
    ("change", "key", "words"),
    [
        ("[metrics]\nsettling = 0.05\n", "metrics.settling", "unknown key"),
        ("[vehicle]\nmass = -0.8\n", "vehicle.mass", "greater than 0"),
        ("[vehicle]\nmass = nan\n", "vehicle.mass", "finite"),
        ("[vehicle]\nmass = inf\n", "vehicle.mass", "finite"),
        ('[vehicle]\nmass = "heavy"\n', "vehicle.mass", "number"),
        ("[controller.lqr]\nr = [1.0, 2.0]\n", "controller.lqr.r", "at least 4"),
        ('[controller]\ntype = "nope"\n', "controller.type", "lqr"),
        ("[sensor_noise]\nposition = -1.0\n", "sensor_noise.position", "greater than or equal"),
    ],
)
def test_bad_values_name_the_key(change: str, key: str, words: str) -> None:
    msg = _error(scenario_text(DRONE, extra=change))
    assert f": {key}: " in msg
    assert words in msg


def test_negative_time_step() -> None:
    text = scenario_text(DRONE).replace("dt_physics = 0.001", "dt_physics = -0.001")
    msg = _error(text)
    assert "simulation.dt_physics" in msg and "greater than 0" in msg


def test_unknown_key_in_a_drone_has_its_full_path() -> None:
    msg = _error(scenario_text(DRONE + 'colour = "red"\n'))
    assert ": drones.list[0].colour: unknown key" in msg


def test_unknown_key_in_an_event_has_its_full_path() -> None:
    extra = '[[events]]\ntype = "wind"\nstart = 1.0\nend = 2.0\nforce = [1.0, 0.0, 0.0]\ngust = 1\n'
    msg = _error(scenario_text(DRONE) + extra)
    assert ": events[0].gust: unknown key" in msg


def test_missing_required_key() -> None:
    msg = _error(scenario_text(DRONE).replace("duration = 2.0\n", ""))
    assert ": duration: missing required key" in msg


def test_toml_syntax_error_gives_the_line() -> None:
    msg = _error(scenario_text(DRONE) + "[broken\n")
    assert "TOML syntax error" in msg and "line" in msg


def test_rates_must_divide() -> None:
    text = scenario_text(DRONE).replace("dt_control = 0.005", "dt_control = 0.0025")
    text = text.replace("dt_physics = 0.001", "dt_physics = 0.001")
    msg = _error(text)
    assert "simulation.dt_control" in msg and "multiple" in msg


def test_event_names_an_unknown_drone() -> None:
    extra = '[[events]]\ntype = "rotor_failure"\ntime = 1.0\ndrone = "zz"\nrotor = 1\n'
    msg = _error(scenario_text(DRONE) + extra)
    assert ": events[0].drone: no drone with id 'zz'" in msg


def test_duplicate_drone_ids() -> None:
    msg = _error(scenario_text(DRONE + DRONE))
    assert "drone id 'a' is used twice" in msg


def test_unsorted_waypoints() -> None:
    drones = DRONE + "waypoints = [{ time = 2.0, position = [0.0, 0.0, 5.0] },"
    drones += " { time = 1.0, position = [0.0, 0.0, 6.0] }]\n"
    msg = _error(scenario_text(drones))
    assert "drones.list[0]" in msg and "increasing" in msg


def test_missing_file_and_unknown_name() -> None:
    with pytest.raises(ScenarioError, match=r"^nope\.toml: no such file$"):
        load_scenario("nope.toml")
    with pytest.raises(ScenarioError, match="no such file or built-in scenario"):
        load_scenario("nope")


def test_scenario_is_frozen() -> None:
    sc = load_scenario("step-response")
    with pytest.raises(ValueError):
        sc.drones[0].initial_position[0] = 1.0
    with pytest.raises(AttributeError):
        sc.duration = 3.0  # type: ignore[misc]


CASES = """
[cases.heavy.mismatch]
mass_scale = [1.5, 1.5]

[[cases.gusty.events]]
type = "wind"
start = 0.1
end = 0.5
force = [1.0, 0.0, 0.0]
"""


def test_cases_overlay_the_file() -> None:
    text = scenario_text(DRONE) + CASES
    nominal = parse_scenario(text)
    assert nominal.case == "nominal" and nominal.cases == ("nominal", "heavy", "gusty")
    assert nominal.mismatch.mass_scale == [1.0, 1.0] and nominal.winds == ()
    assert parse_scenario(text, case="heavy").mismatch.mass_scale == [1.5, 1.5]
    gusty = parse_scenario(text, case="gusty")
    assert gusty.case == "gusty" and gusty.winds[0].force == (1.0, 0.0, 0.0)


def test_a_bad_case_names_the_case() -> None:
    msg = _error(scenario_text(DRONE) + CASES.replace("[1.5, 1.5]", "[1.5, -1.0]"))
    assert msg.startswith("bad.toml: cases.heavy: mismatch.mass_scale[1]: ")
    with pytest.raises(ScenarioError, match="no case 'nope'"):
        parse_scenario(scenario_text(DRONE) + CASES, "bad.toml", case="nope")
