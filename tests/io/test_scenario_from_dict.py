"""Scenarios built in Python, from a dict or from spec objects, are held to a file's rules:
the same schema, cross-key rules and cases, and the same one-line errors naming the key
path (with no file name)."""

from __future__ import annotations

import copy
import tomllib
from typing import Any

import numpy as np
import pytest
import tomli_w
from hypothesis import given, settings
from hypothesis import strategies as st

from formflight.errors import FormflightError, ScenarioError
from formflight.io.scenario import (
    Scenario,
    builtin_names,
    builtin_text,
    load_scenario,
    parse_scenario,
    scenario_from_dict,
    scenario_from_spec,
)
from formflight.io.schema import (
    ControllerSpec,
    DroneSpec,
    DronesSpec,
    FormationSpec,
    RotorFailureSpec,
    ScenarioSpec,
    SMCSpec,
    WaypointSpec,
    WindSpec,
)
from tests.fuzz.conftest import FUZZ
from tests.fuzz.mutate import mutate_tree
from tests.io.scenario_equal import scenario_differences


def _tree() -> dict[str, Any]:
    """A leader L, its followers A and B, and A's follower C."""
    return {
        "schema_version": 1,
        "name": "tree",
        "duration": 2.0,
        "formation": {"safe_distance": 0.8},
        "drones": {
            "list": [
                {
                    "id": "L",
                    "initial_position": [0.0, 0.0, 3.0],
                    "waypoints": [{"time": 0.5, "position": [0.5, 0.0, 3.0]}],
                },
                {
                    "id": "A",
                    "parent": "L",
                    "offset": [-1.0, 1.0, 0.0],
                    "initial_position": [-1.0, 1.0, 3.0],
                },
                {
                    "id": "B",
                    "parent": "L",
                    "offset": [-1.0, -1.0, 0.0],
                    "initial_position": [-1.0, -1.0, 3.0],
                },
                {
                    "id": "C",
                    "parent": "A",
                    "offset": [-1.0, 0.0, 0.0],
                    "initial_position": [-2.0, 1.0, 3.0],
                },
            ]
        },
    }


def _set(tree: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    """``tree`` with the value at a dotted path (``drones.list.3.parent``) set, or deleted
    when ``value`` is ``...``."""
    *head, last = path.split(".")
    node: Any = tree
    for part in head:
        node = node[int(part)] if part.isdigit() else node[part]
    if value is ...:
        del node[last]
    else:
        node[int(last) if last.isdigit() else last] = value
    return tree


_WIND = {"type": "wind", "start": 0.5, "end": 0.2, "force": [1.0, 0.0, 0.0]}
BAD = [
    ("drones.list.3.parent", "Z", "drones.list[3].parent: no drone with id 'Z'"),
    ("drones.list.3.parent", "C", "drones.list[3].parent: a drone cannot be its own parent"),
    ("drones.list.1.id", "L", "drones.list[1].id: drone id 'L' is used twice"),
    (
        "drones.list.2.offset",
        [1.0, 2.0],
        "drones.list[2].offset: List should have at least 3 items after validation, not 2 "
        "(got [1.0, 2.0])",
    ),
    ("drones.list.1.colour", "red", "drones.list[1].colour: unknown key"),
    (
        "drones.list.2.waypoints",
        [{"time": 1.0, "position": [0.0, 0.0, 3.0]}],
        "drones.list[2].waypoints: a follower's setpoints come from its parent",
    ),
    (
        "drones.list.0.waypoints.0.time",
        3.0,
        "drones.list[0].waypoints[0].time: 3 s is not before the end of the run (duration 2 s)",
    ),
    (
        "drones.list.0.initial_position",
        [0.0, 0.0, -1.0],
        "drones.list[0].initial_position: z = -1 m starts below the ground "
        "(simulation.ground_altitude 0 m)",
    ),
    ("duration", ..., "duration: missing required key"),
    ("duration", "2", "duration: Input should be a valid number (got '2')"),
    (
        "simulation",
        {"dt_control": 0.0015},
        "simulation.dt_control: 0.0015 is not a whole multiple of dt_physics (0.001)",
    ),
    (
        "controller",
        {"smc": {"lead_zero": 8.0, "lead_pole": 4.0}},
        "controller.smc: Value error, lead_zero (8.0) must be below lead_pole (4.0) "
        "(got {'lead_zero': 8.0, 'lead_pole': 4.0})",
    ),
    (
        "events",
        [{"type": "rotor_failure", "time": 1.0, "drone": "Q", "rotor": 1}],
        "events[0].drone: no drone with id 'Q'",
    ),
    (
        "events",
        [{"type": "rotor_failure", "time": 1.0, "drone": "A", "rotor": 5}],
        "events[0].rotor: Input should be less than or equal to 4 (got 5)",
    ),
    (
        "events",
        [_WIND],
        f"events[0]: Value error, end (0.2) must be after start (0.5) (got {_WIND!r})",
    ),
    ("formation", ..., "drones.list[1].parent: a parent or offset needs a [formation] table"),
    (
        "cases",
        {"heavy": {"vehicle": {"mass": -1.0}}},
        "cases.heavy: vehicle.mass: Input should be greater than 0 (got -1.0)",
    ),
    (
        "cases",
        {"late": {"metrics": {"step_time": 5.0}}},
        "cases.late: metrics.step_time: 5 s is not before the end of the run (duration 2 s)",
    ),
    ("cases", {"nominal": {"seed": 1}}, "cases.nominal: the nominal case is the file itself"),
    ("cases", {"odd": 3}, "cases: must be tables, [cases.NAME]"),
]


@pytest.mark.parametrize(("path", "value", "message"), BAD, ids=[b[2][:40] for b in BAD])
def test_a_bad_dict_is_refused_in_one_line_naming_the_key_path(
    path: str, value: Any, message: str
) -> None:
    bad = _set(_tree(), path, value)
    with pytest.raises(FormflightError) as err:
        scenario_from_dict(bad)
    assert str(err.value) == message
    # The same dict as a file: the same line after the file's name.
    with pytest.raises(FormflightError) as from_file:
        parse_scenario(tomli_w.dumps(bad), "f.toml")
    assert str(from_file.value) == f"f.toml: {message}"
    assert type(from_file.value) is type(err.value)


def test_a_named_source_starts_the_message() -> None:
    bad = _set(_tree(), "drones.list.3.parent", "Z")
    with pytest.raises(ScenarioError, match=r"^notebook: drones.list\[3\].parent: no drone"):
        Scenario.from_dict(bad, source="notebook")


def test_what_no_file_can_hold_is_refused_in_one_line_too() -> None:
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(_set(_tree(), "simulation", {1: 0.001}))
    assert str(err.value) == "simulation: keys are strings, not 1"
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(["not", "a", "dict"])  # type: ignore[arg-type]
    assert str(err.value) == "a scenario is a dict of tables and values, not list"
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(_set(_tree(), "seed", None))
    assert str(err.value) == "seed: Input should be a valid integer (got None)"
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(_tree(), case="windy")
    assert str(err.value) == "cases: no case 'windy' (the file has nominal)"


@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_case_from_its_dict_equals_the_file(name: str) -> None:
    tables = tomllib.loads(builtin_text(name))
    for case in load_scenario(name).cases:
        from_file = load_scenario(name, case)
        from_dict = scenario_from_dict(tables, case=case)
        assert scenario_differences(from_file, from_dict) == []
        assert (from_dict.case, from_dict.cases, from_dict.source) == (case, from_file.cases, "")


def test_the_dict_is_not_changed_and_cases_overlay_it_like_a_file() -> None:
    tree = _tree()
    tree["events"] = [{"type": "wind", "start": 0.5, "end": 1.0, "force": [0.0, 0.5, 0.0]}]
    tree["cases"] = {
        "gust": {
            "seed": 4,
            "simulation": {"dt_log": 0.02},
            "events": [{"type": "rotor_failure", "time": 1.0, "drone": "C", "rotor": 2}],
        }
    }
    before = copy.deepcopy(tree)
    gust = scenario_from_dict(tree, case="gust")
    assert tree == before
    nominal = scenario_from_dict(tree)
    assert (nominal.seed, nominal.simulation.dt_log, nominal.rotor_failures) == (0, 0.01, ())
    # Tables merge key by key, events add to the file's.
    assert (gust.seed, gust.simulation.dt_log, gust.simulation.dt_physics) == (4, 0.02, 0.001)
    assert len(gust.winds) == 1 and [(f.drone, f.rotor) for f in gust.rotor_failures] == [(3, 1)]
    assert gust.cases == ("nominal", "gust")


def test_tuples_and_numpy_values_stand_for_toml_arrays_and_numbers() -> None:
    tree = _tree()
    leader = tree["drones"]["list"][0]
    leader["initial_position"] = np.array([0.0, 0.0, 3.0])
    leader["waypoints"] = [{"time": np.float64(0.5), "position": (0.5, 0.0, np.float32(3.0))}]
    tree["seed"] = np.int64(0)
    assert scenario_differences(scenario_from_dict(_tree()), scenario_from_dict(tree)) == []


def _tree_spec() -> ScenarioSpec:
    """``_tree()`` built from spec objects."""
    return ScenarioSpec(
        schema_version=1,
        name="tree",
        duration=2.0,
        formation=FormationSpec(safe_distance=0.8),
        drones=DronesSpec(
            list=[
                DroneSpec(
                    id="L",
                    initial_position=(0.0, 0.0, 3.0),
                    waypoints=[WaypointSpec(time=0.5, position=(0.5, 0.0, 3.0))],
                ),
                DroneSpec(
                    id="A", parent="L", offset=(-1.0, 1.0, 0.0), initial_position=(-1.0, 1.0, 3.0)
                ),
                DroneSpec(
                    id="B", parent="L", offset=(-1.0, -1.0, 0.0), initial_position=(-1, -1, 3.0)
                ),
                DroneSpec(
                    id="C", parent="A", offset=(-1.0, 0.0, 0.0), initial_position=(-2.0, 1.0, 3.0)
                ),
            ]
        ),
    )


def test_spec_objects_give_the_scenario_their_dict_gives() -> None:
    from_spec = Scenario.from_spec(_tree_spec())
    assert scenario_differences(scenario_from_dict(_tree()), from_spec) == []
    # Spec objects inside a dict, and as a case's overlay.
    tree = _tree()
    tree["controller"] = ControllerSpec(type="smc", smc=SMCSpec(kp=10.0))
    smc = scenario_from_dict(tree)
    assert (smc.controller.type, smc.controller.smc.kp, smc.controller.smc.kd) == ("smc", 10.0, 8.0)
    wind = WindSpec(type="wind", start=0.2, end=1.0, shape="gust", force=(0.0, 0.3, 0.0))
    windy = scenario_from_spec(_tree_spec(), case="windy", cases={"windy": {"events": [wind]}})
    assert [(w.start, w.shape, w.force) for w in windy.winds] == [(0.2, "gust", (0.0, 0.3, 0.0))]


def test_a_bad_spec_object_is_refused_in_one_line_naming_its_class_and_key() -> None:
    with pytest.raises(ScenarioError) as err:
        DroneSpec(id="A", offset=(1.0, 2.0))
    assert str(err.value) == (
        "DroneSpec.offset: List should have at least 3 items after validation, not 2 "
        "(got [1.0, 2.0])"
    )
    with pytest.raises(ScenarioError) as err:
        DronesSpec(list=[{"id": "A", "pad": [0.0, "x"]}])
    assert str(err.value) == "DronesSpec.list[0].pad[1]: Input should be a valid number (got 'x')"
    with pytest.raises(ScenarioError) as err:
        RotorFailureSpec(type="rotor_failure", time=1.0, drone="A", rotor=0)
    assert str(err.value) == (
        "RotorFailureSpec.rotor: Input should be greater than or equal to 1 (got 0)"
    )
    with pytest.raises(ScenarioError) as err:
        WindSpec(type="wind", start=1.0, end=0.5, force=(0.0, 0.0, 1.0))
    assert str(err.value).startswith("WindSpec: Value error, end (0.5) must be after start (1.0)")


def test_a_spec_changed_without_validation_is_checked_when_resolved() -> None:
    spec = _tree_spec().model_copy(update={"duration": -1.0})  # pydantic does not check it
    with pytest.raises(ScenarioError) as err:
        scenario_from_spec(spec)
    assert str(err.value) == "duration: Input should be greater than 0 (got -1.0)"
    with pytest.raises(ScenarioError, match="^expected a ScenarioSpec, not dict$"):
        scenario_from_spec(_tree())  # type: ignore[arg-type]


@pytest.mark.parametrize("name", builtin_names())
@settings(FUZZ, max_examples=25)
@given(data=st.data())
def test_a_mutated_builtin_dict_is_judged_as_its_file_is(name: str, data: st.DataObject) -> None:
    """Whatever a mutated built-in holds, the dict and the file agree: the same scenario, or
    the same one-line error after the file's name."""
    tree, _ = mutate_tree(data.draw, tomllib.loads(builtin_text(name)))
    try:
        text = tomli_w.dumps(tree)
    except (TypeError, ValueError):  # not a tree a file can hold
        return
    try:
        from_file: Scenario | str = parse_scenario(text, "f.toml")
    except FormflightError as exc:
        from_file = str(exc)
    try:
        from_dict: Scenario | str = scenario_from_dict(tree)
    except FormflightError as exc:
        from_dict = str(exc)
        assert "\n" not in from_dict
    if isinstance(from_file, str):
        assert from_file == f"f.toml: {from_dict}"
    else:
        assert isinstance(from_dict, Scenario)
        assert scenario_differences(from_file, from_dict) == []
