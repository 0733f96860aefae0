"""The resolved scenario is the single source: what ``replace`` changes, the run,
the metrics, the saved file and the plots all see; ``to_toml`` loads back equal."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import formflight
from formflight.dynamics.deck import Deck
from formflight.errors import ScenarioError
from formflight.io.results import load, save
from formflight.io.scenario import (
    RadioFailure,
    RotorFailure,
    Wind,
    builtin_names,
    load_scenario,
    parse_scenario,
    scenario_of,
)
from formflight.io.schema import (
    BurstSpec,
    CommunicationSpec,
    ControllerSpec,
    DroneLinksSpec,
    FailureDetectionSpec,
    FormationSpec,
    LandingSpec,
    MetricsSpec,
    MismatchSpec,
    NoiseSpec,
)
from formflight.metrics import summarize
from formflight.viz.runinfo import run_info
from tests.conftest import make_scenario
from tests.io.scenario_equal import scenario_differences

TREE = """
[formation]
safe_distance = 0.8

[[drones.list]]
id = "L"
initial_position = [0.0, 0.0, 3.0]
waypoints = [{ time = 0.5, position = [0.5, 0.0, 3.0] }]

[[drones.list]]
id = "A"
parent = "L"
offset = [-1.0, 1.0, 0.0]
initial_position = [-1.0, 1.0, 3.0]

[[drones.list]]
id = "B"
parent = "L"
offset = [-1.0, -1.0, 0.0]
initial_position = [-1.0, -1.0, 3.0]
"""


def _reloaded(sc: formflight.io.scenario.Scenario) -> formflight.io.scenario.Scenario:
    again = parse_scenario(sc.to_toml(), sc.source)
    return dataclasses.replace(again, case=sc.case, cases=sc.cases)


@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_case_written_as_toml_loads_back_equal(name: str) -> None:
    for case in load_scenario(name).cases:
        sc = load_scenario(name, case)
        assert scenario_differences(sc, _reloaded(sc)) == []


def test_the_changed_metrics_and_seed_reach_the_metrics_and_the_result() -> None:
    sc = load_scenario("waypoints").replace(
        metrics=MetricsSpec(collision_distance=5.0), seed=7, duration=10.0
    )
    res = formflight.run(sc)
    assert formflight.summarize(res).swarm.collision_distance_m == 5.0
    back = scenario_of(res)
    assert back is not None and back.seed == 7 and back.metrics.collision_distance == 5.0


def _changed_everything() -> tuple[
    formflight.io.scenario.Scenario, formflight.io.scenario.Scenario
]:
    base = make_scenario(TREE, duration=2.0)
    four = (
        *base.drones,
        dataclasses.replace(
            base.drones[2],
            id="C",
            parent="A",
            offset=np.array([-1.0, 0.0, 0.0]),
            initial_position=np.array([-2.0, 1.0, 3.0]),
        ),
    )
    changes = {
        "name": "changed",
        "description": "every field changed in Python",
        "duration": 1.5,
        "seed": 9,
        "simulation": base.simulation.model_copy(
            update={"dt_log": 0.02, "mixer": "cross", "on_divergence": "crash"}
        ),
        "model": base.model.replace(mass=0.9, max_rotor_thrust=5.0),
        "controller": ControllerSpec(type="smc"),
        "noise": NoiseSpec(position=0.001),
        "mismatch": MismatchSpec(mass_scale=[0.9, 1.1]),
        "metrics": MetricsSpec(collision_distance=5.0, settling_band=0.05, step_time=0.5),
        "drones": four,
        "rotor_failures": (RotorFailure(1.0, 3, 0),),
        "winds": (Wind(0.2, 1.0, "gust", (0.0, 0.3, 0.0), (1, 2)),),
        "formation": FormationSpec(safe_distance=0.9, max_speed=1.5, coupling="loose"),
        "failure_detection": FailureDetectionSpec(latency=0.1),
        "communication": CommunicationSpec(
            delay=0.02,
            burst=BurstSpec(p_bad=0.1, p_good=0.5),
            drones=[DroneLinksSpec(ids=["B"], loss=0.2)],
        ),
        "radio_failures": (RadioFailure(1.2, 2, "send"),),
        "deck": Deck(position=(30.0, 0.0, 0.5), velocity=(0.5, 0.0), length=3.0, width=2.0),
    }
    return base, base.replace(**changes)


def test_every_replaced_field_is_seen_by_the_run_the_metrics_the_file_and_the_plots(
    tmp_path: object,
) -> None:
    base, sc = _changed_everything()
    changed = {name.split("[")[0] for name in scenario_differences(base, sc)}
    # Every field but source, case, cases and landing (its own test below).
    assert len(changed) == len(dataclasses.fields(sc)) - 4
    res = formflight.run(sc)
    # The run.
    assert res.time[-1] == pytest.approx(1.5) and np.allclose(np.diff(res.time), 0.02)
    assert (res.seed, res.controller, res.drone_ids) == (9, "smc", ("L", "A", "B", "C"))
    # The drones keep their own plants (0.8 kg), scaled by the new mismatch.
    masses = np.array([p.mass for p in res.plant])
    assert np.all((masses >= 0.72) & (masses <= 0.88)) and np.ptp(masses) > 0
    kinds = {(e.kind, e.drone) for e in res.events}
    assert ("rotor_failure", 3) in kinds and ("wind", -1) in kinds
    assert ("motor_cut", 3) in kinds  # C lost an engine: its attitude ran away
    assert ("radio_failure", 2) in kinds  # B's radio stopped sending
    # The links: delayed and lossy, so packets were lost and the data acted on was old.
    assert res.links is not None and res.links.lost > 0 and res.links.age_mean_s >= 0.02
    # The metrics.
    metrics = summarize(res)
    assert metrics.swarm.collision_distance_m == 5.0
    assert res.settling_band == 0.05 and res.step_time == 0.5
    # The saved file and the scenario read back from it.
    path = save(res, tmp_path / "r.nc")  # type: ignore[operator]
    for carried in (scenario_of(res), scenario_of(load(path))):
        assert carried is not None
        assert scenario_differences(sc, carried) == []
    # The plots.
    info = run_info(res)
    assert info.parent is not None and info.parent.tolist() == [-1, 0, 0, 1]
    assert info.safe_distance == 0.9 and info.collision_distance == 5.0
    assert info.deck == sc.deck


def test_a_replaced_landing_table_is_carried_by_the_result_text() -> None:
    sc = load_scenario("moving-platform-landing")
    landing = LandingSpec(approach_height=2.0, touchdown_speed=0.05)
    new = sc.replace(landing=landing)
    assert new.landing == landing and _reloaded(new).landing == landing


def test_a_bigger_formation_built_by_replace_is_the_tree_the_plots_draw() -> None:
    sc = load_scenario("hierarchical-formation")
    leader = sc.drones[0]
    followers = tuple(
        dataclasses.replace(
            sc.drones[1],
            id=f"f{k}",
            parent=leader.id,
            offset=np.array([-1.0, 1.2 * (k + 1), 0.0]),
            initial_position=np.array([-1.0, 1.2 * (k + 1), 0.0]),
        )
        for k in range(99)
    )
    big = sc.replace(drones=(leader, *followers))
    assert big.n_drones == 100
    back = _reloaded(big)
    assert back.n_drones == 100 and [d.parent for d in back.drones[1:]] == ["L"] * 99


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"metrics": MetricsSpec(step_time=24.0)}, "metrics.step_time"),
        ({"duration": 5.0}, "waypoints[2].time"),
        ({"duration": 1.23}, "duration"),
        ({"rotor_failures": (RotorFailure(99.0, 0, 0),)}, "events[0].time"),
    ],
)
def test_replace_checks_the_new_scenario_like_a_file(changes: dict, key: str) -> None:
    sc = load_scenario("waypoints")
    with pytest.raises(ScenarioError) as info:
        sc.replace(**changes)
    assert key in str(info.value) and "\n" not in str(info.value)
