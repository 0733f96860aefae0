"""The sweep's grid, before anything runs: settings, seeds, keys, validation, run ids."""

from __future__ import annotations

import pytest

from formflight.errors import InvalidArgumentError, ScenarioError
from formflight.studies import sweep as sw


@pytest.mark.parametrize(
    ("text", "key", "values"),
    [
        ("formation.max_speed=0.5,1,2", "formation.max_speed", (0.5, 1, 2)),
        ("controller.lqr.r=[1, 2, 3, 4],[5, 6, 7, 8]", "controller.lqr.r",
         ([1, 2, 3, 4], [5, 6, 7, 8])),
        ("controller.type=lqr,\"smc\"", "controller.type", ("lqr", "smc")),
        ("simulation.plant = linear", "simulation.plant", ("linear",)),
        ("a.b=true,false", "a.b", (True, False)),
        ("a.b={ x = 1, y = 2 },3", "a.b", ({"x": 1, "y": 2}, 3)),
    ],
)  # fmt: skip
def test_a_setting_reads_toml_values_split_on_top_level_commas(
    text: str, key: str, values: tuple
) -> None:
    assert sw.parse_setting(text) == sw.Setting(key, values)


@pytest.mark.parametrize("text", ["novalue", "=1,2", "a.b=", "a.b=1,[2"])
def test_a_malformed_setting_is_refused(text: str) -> None:
    with pytest.raises(InvalidArgumentError, match="--set"):
        sw.parse_setting(text)


def test_seeds_are_ranges_and_lists_in_order_each_once() -> None:
    assert sw.parse_seeds("0-3") == (0, 1, 2, 3)
    assert sw.parse_seeds("5,0-2,1") == (5, 0, 1, 2)
    assert len(sw.parse_seeds("0-199")) == 200
    for bad in ("3-1", "x", "-2", "1-"):
        with pytest.raises(InvalidArgumentError, match="--seeds"):
            sw.parse_seeds(bad)


def test_a_dotted_key_with_indices_reaches_the_value() -> None:
    tables = {"drones": {"list": [{"id": "a"}, {"id": "b", "mass": 1.0}]}}
    assert sw._put(tables, "drones.list[1].mass", 2.0, create=True)
    assert tables["drones"]["list"][1]["mass"] == 2.0
    assert sw._put(tables, "formation.max_speed", 3.0, create=True)
    assert tables["formation"] == {"max_speed": 3.0}
    assert not sw._put(tables, "metrics.step_time", 1.0, create=False)
    with pytest.raises(InvalidArgumentError, match=r"no element \[5\]"):
        sw._put(tables, "drones.list[5].mass", 1.0, create=True)
    with pytest.raises(InvalidArgumentError, match="is a value, not a table"):
        sw._put(tables, "formation.max_speed.x", 1.0, create=True)


def test_the_grid_is_every_combination_with_stable_distinct_ids() -> None:
    settings = [sw.parse_setting("formation.max_speed=0.5,1.0")]
    plan = sw.plan_sweep("hierarchical-formation", settings, ("nominal", "mismatch"),
                         ("lqr", "smc"), (0, 1, 2))  # fmt: skip
    runs = plan.runs()
    assert len(runs) == 2 * 2 * 2 * 3
    assert len({r.run_id for r in runs}) == len(runs)
    again = sw.plan_sweep("hierarchical-formation", settings, ("nominal", "mismatch"),
                          ("lqr", "smc"), (0, 1, 2)).runs()  # fmt: skip
    assert [r.run_id for r in again] == [r.run_id for r in runs]
    assert (runs[0].params, runs[0].case, runs[0].controller, runs[0].seed) == (
        (("formation.max_speed", 0.5),),
        "nominal",
        "lqr",
        0,
    )
    # The run's scenario has the setting, the seed and the case.
    sc = plan.scenario(runs[-1])
    assert (sc.formation.max_speed, sc.seed, sc.case) == (1.0, 2, "mismatch")


def test_a_setting_wins_over_a_case_that_sets_the_same_key() -> None:
    setting = sw.parse_setting("mismatch.mass_scale=[1.0, 1.0]")
    plan = sw.plan_sweep("hierarchical-formation", [setting], ("mismatch",))
    sc = plan.scenario(plan.runs()[0])
    assert tuple(sc.mismatch.mass_scale) == (1.0, 1.0)


@pytest.mark.parametrize(
    ("setting", "words"),
    [
        ("formation.max_sped=1.0", ["formation", "max_sped"]),
        ("formation.max_speed=1.0,-2.0", ["formation.max_speed", "-2.0"]),
        ("simulation.plant=quantum", ["simulation.plant", "quantum"]),
    ],
)
def test_a_bad_key_or_value_is_one_line_naming_it_before_any_run(
    setting: str, words: list[str]
) -> None:
    with pytest.raises(ScenarioError) as info:
        sw.plan_sweep("hierarchical-formation", [sw.parse_setting(setting)])
    line = str(info.value)
    assert "\n" not in line and line.startswith("hierarchical-formation")
    for w in words:
        assert w in line


def test_unknown_cases_controllers_and_scenarios_are_refused() -> None:
    with pytest.raises(ScenarioError, match="stormy"):
        sw.plan_sweep("hierarchical-formation", cases=("stormy",))
    with pytest.raises(InvalidArgumentError, match="--controllers magic"):
        sw.plan_sweep("hierarchical-formation", controllers=("magic",))
    with pytest.raises(ScenarioError, match="no such file"):
        sw.plan_sweep("no-such-scenario")
