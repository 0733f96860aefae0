"""Scenario files whose [formation] generates the drones: the thesis tree, overrides, errors."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import get_args

import numpy as np
import pytest
import tomli_w

from formflight.errors import ScenarioError
from formflight.io.formation import formation_drones
from formflight.io.scenario import builtin_text, load_scenario, parse_scenario
from formflight.io.schema import ShapeName
from formflight.planning import shapes
from formflight.planning.hierarchy import tree_from_drones
from tests.io.scenario_equal import scenario_differences

THESIS_SLOTS = [
    [0.0, 0.0, 0.0], [-1.0, 1.5, 0.0], [-1.0, 0.0, 0.0], [-1.0, -1.5, 0.0],
    [-2.0, 2.0, 0.0], [-2.0, 1.0, 0.0], [-2.0, 0.0, 0.0], [-3.0, 0.0, 0.0],
    [-2.0, -1.0, 0.0], [-2.0, -2.0, 0.0],
]  # fmt: skip


def _generated_hierarchical(parent_rule: str) -> str:
    """hierarchical-formation.toml with its ten listed drones replaced by a generator."""
    raw = tomllib.loads(builtin_text("hierarchical-formation"))
    leader = raw["drones"]["list"][0]
    raw["formation"].update(
        slots=THESIS_SLOTS,
        spacing=1.0,
        levels=[1, 3, 6],
        parent_rule=parent_rule,
        level_names=["L", "S", "F"],
    )
    raw["drones"] = {"list": [{"id": "L", "waypoints": leader["waypoints"]}]}
    return tomli_w.dumps(raw)


@pytest.mark.parametrize("parent_rule", ["breadth_first", "nearest"])
@pytest.mark.parametrize("case", ["nominal", "mismatch", "disturbance"])
def test_the_thesis_tree_generated_resolves_equal_to_the_listed_file(
    parent_rule: str, case: str
) -> None:
    listed = load_scenario("hierarchical-formation", case=case)
    generated = parse_scenario(_generated_hierarchical(parent_rule), "generated.toml", case)
    assert scenario_differences(listed, generated) == []
    # The numbers themselves, not only their equality: the file's parents and offsets.
    parents = [d.parent for d in generated.drones]
    assert parents == [None, "L", "L", "L", "S1", "S1", "S2", "S2", "S3", "S3"]
    assert generated.drones[7].offset.tolist() == [-2.0, 0.0, 0.0]


BASE = """
schema_version = 1
name = "gen"
duration = 2.0

[formation]
{formation}

[drones.defaults]
waypoints = [{{ time = 0.0, position = [0.0, 0.0, 3.0] }}]
{drones}
"""


def _load(formation: str, drones: str = "") -> object:
    return parse_scenario(BASE.format(formation=formation, drones=drones), "gen.toml")


GRID = 'shape = "grid"\ncount = 9\nspacing = 1.5\nbranching = 4\nparent_rule = "nearest"'


def test_a_generated_grid_resolves_to_its_drone_tables_listed() -> None:
    sc = _load(GRID)
    tables = formation_drones(
        {"shape": "grid", "count": 9, "spacing": 1.5, "branching": 4, "parent_rule": "nearest"}
    )
    tables[0]["waypoints"] = [{"time": 0.0, "position": [0.0, 0.0, 3.0]}]
    listed = {
        "schema_version": 1,
        "name": "gen",
        "duration": 2.0,
        "formation": {},
        "drones": {"list": tables},
    }
    assert scenario_differences(sc, parse_scenario(tomli_w.dumps(listed), "listed.toml")) == []
    assert sc.n_drones == 9 and sc.drones[0].id == "d0"
    # Only the leader takes the default waypoints; the followers' come from their parents.
    assert sc.drones[0].waypoint_setpoints[-1, :3].tolist() == [0.0, 0.0, 3.0]
    assert [d.parent for d in sc.drones].count(None) == 1


def test_the_drones_start_on_the_ground_by_default() -> None:
    text = BASE.format(formation=GRID, drones="").replace(
        "duration = 2.0\n", "duration = 2.0\n[simulation]\nground_altitude = 2.0\n"
    )
    sc = parse_scenario(text.replace("3.0] }]", "5.0] }]"), "gen.toml")
    assert all(d.initial_position[2] == 2.0 for d in sc.drones)


def test_a_listed_entry_overrides_one_generated_drone() -> None:
    plain = _load(GRID)
    sc = _load(
        GRID,
        '[[drones.list]]\nid = "d3"\ninitial_yaw = 0.5\nplant = { mass = 1.0 }\n'
        '[[drones.list]]\nid = "d8"\nparent = "d0"\noffset = [2.0, 2.0, 0.0]\n',
    )
    d3 = sc.drones[3]
    assert d3.initial_yaw == 0.5 and d3.plant.mass == 1.0
    # Its generated keys stay.
    assert d3.parent == plain.drones[3].parent
    assert np.array_equal(d3.offset, plain.drones[3].offset)
    assert np.array_equal(d3.initial_position, plain.drones[3].initial_position)
    assert sc.drones[8].parent == "d0" and sc.drones[8].offset.tolist() == [2.0, 2.0, 0.0]
    # Every other drone as generated.
    diffs = scenario_differences(plain, sc)
    assert sorted(diffs) == sorted(
        [
            "drones[3].initial_yaw",
            "drones[3].waypoint_setpoints",  # a follower holds its start, yaw included
            "drones[3].plant",
            "drones[8].parent",
            "drones[8].offset",
        ]
    )


def test_a_generated_scenario_written_as_a_file_loads_back_equal() -> None:
    sc = _load(GRID, '[[drones.list]]\nid = "d2"\ninitial_yaw = 0.25\n')
    again = parse_scenario(sc.to_toml(), "again.toml")
    assert scenario_differences(sc, again) == []


def test_the_ten_thousand_drone_example_resolves_into_one_tree() -> None:
    sc = load_scenario(Path(__file__).parents[2] / "examples" / "swarm-10000.toml")
    assert sc.n_drones == 10_000
    depth = tree_from_drones(sc.drones).depth()
    assert np.bincount(depth).tolist() == [1, 8, 64, 512, 4096, 5319]
    assert len({d.id for d in sc.drones}) == 10_000
    assert sum(d.parent is None for d in sc.drones) == 1


def test_the_schema_lists_the_shape_families() -> None:
    assert set(get_args(ShapeName)) == set(shapes.SHAPES)


@pytest.mark.parametrize(
    ("formation", "drones", "key", "words"),
    [
        (GRID.replace('"grid"', '"star"'), "", "formation.shape", "Input should be"),
        (GRID.replace("count = 9", "count = 0"), "", "formation.count", "greater than"),
        (GRID.replace("count = 9", "count = 9.0"), "", "formation.count", "integer"),
        (GRID.replace("count = 9\n", ""), "", "formation.count", "missing"),
        (GRID.replace("spacing = 1.5\n", ""), "", "formation.spacing", "missing"),
        (GRID.replace("spacing = 1.5", "spacing = -1.5"), "", "formation.spacing", "greater"),
        (GRID + "\ncolour = 1", "", "formation.colour", "unknown key"),
        (GRID + "\nlevels = [1, 8]", "", "formation.levels", "not both"),
        (GRID.replace("branching = 4", "levels = [1, 3, 4]"), "", "formation.levels", "add up"),
        (GRID.replace("branching = 4", "levels = [3, 6]"), "", "formation.levels", "must be 1"),
        (GRID.replace("branching = 4\n", ""), "", "formation.branching", "neither"),
        (GRID + '\nstart = "air"', "", "formation.start", "Input should be"),
        (
            GRID.replace('"grid"', '"cube"').replace("count = 9", "count = 8")
            + '\nstart = "below"',
            "",
            "formation.start",
            '"grid"',
        ),
        (GRID + '\nlevel_names = ["L", "S"]', "", "formation.level_names", "levels"),
        (GRID + "\nslots = [[0.0, 0.0, 0.0]]", "", "formation.slots", "not both"),
        (GRID.replace('"nearest"', '"far"'), "", "formation.parent_rule", "Input should be"),
        (GRID, '[[drones.list]]\nid = "x"\n', "drones.list[0].id", "no generated drone 'x'"),
        (GRID, "[[drones.list]]\ninitial_yaw = 1.0\n", "drones.list[0].id", "names the drone"),
        (
            GRID,
            '[[drones.list]]\nid = "d1"\n[[drones.list]]\nid = "d1"\n',
            "drones.list[1].id",
            "used twice",
        ),
        (
            GRID,
            '[[drones.list]]\nid = "d4"\nwaypoints = [{ time = 0.0, position = [1.0, 0.0, 1.0] }]',
            "drones.list[0].waypoints",
            "from its parent",
        ),
        (
            GRID + "\nleader_start = [0.0, 0.0, -1.0]",
            "",
            "formation (drone d0).initial_position",
            "below the ground",
        ),
    ],
)
def test_bad_formation_keys_are_one_line_naming_the_key(
    formation: str, drones: str, key: str, words: str
) -> None:
    with pytest.raises(ScenarioError) as info:
        _load(formation, drones)
    assert info.value.key == key, str(info.value)
    assert words in info.value.message
    assert "\n" not in str(info.value) and str(info.value).startswith("gen.toml: ")


def test_generator_keys_need_a_shape_and_drones_are_needed_without_one() -> None:
    listed = '\n[[drones.list]]\nid = "a"\ninitial_position = [0.0, 0.0, 1.0]\n'
    with pytest.raises(ScenarioError) as info:
        _load("count = 9", listed)
    assert info.value.key == "formation.count" and "needs a shape" in info.value.message
    with pytest.raises(ScenarioError) as info:
        parse_scenario('schema_version = 1\nname = "x"\nduration = 1.0\n', "x.toml")
    assert info.value.key == "drones" and "missing" in info.value.message
    with pytest.raises(ScenarioError) as info:
        parse_scenario('schema_version = 1\nname = "x"\nduration = 1.0\n[drones]\n', "x.toml")
    assert info.value.key == "drones.list"


def test_formation_drones_errors_name_the_formation_key() -> None:
    with pytest.raises(ScenarioError) as info:
        formation_drones({"shape": "grid", "count": 4, "spacing": "1", "branching": 2})
    assert info.value.key == "formation.spacing"
    with pytest.raises(ScenarioError) as info:
        formation_drones({"count": 4, "spacing": 1.0, "branching": 2})
    assert info.value.key == "formation.shape"
