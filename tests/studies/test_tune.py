"""Tuning with optuna on dask: the knobs, the specification, the samplers, resuming.

Expectations: the knobs written out against the schema's defaults and the file; the
verdict against the run flown directly and the rules of the specification; the grid
against the tuning script's 27 points; a resumed study against the one it continues.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from formflight.errors import InvalidArgumentError
from formflight.io.scenario import load_scenario
from formflight.io.schema import LQRSpec, SMCSpec
from formflight.metrics import summarize
from formflight.simulation.run import run
from formflight.studies import sweep as sw
from formflight.studies import tune as tn

ONE = {"q_integral": 1.0, "q_velocity": 1.0, "q_position": 1.0}


def test_a_knob_scales_the_defaults_and_the_file_keeps_the_rest() -> None:
    sc = load_scenario("hierarchical-formation")
    lqr = tn.tuned_controller(sc, "lqr", {"q_integral": 2.0, "q_velocity": 3.0,
                                          "q_position": 0.5}).lqr  # fmt: skip
    d, f = LQRSpec(), sc.controller.lqr
    assert lqr.q_integral == [2.0 * v for v in d.q_integral]
    assert lqr.q_state[0:3] == [3.0 * v for v in d.q_state[0:3]]
    assert lqr.q_state[9:12] == [0.5 * v for v in d.q_state[9:12]]
    assert lqr.q_state[3:9] == f.q_state[3:9]
    assert (lqr.r, lqr.design, lqr.integral_error) == (f.r, f.design, f.integral_error)
    smc = tn.tuned_controller(sc, "smc", {"kp": 2.0, "kd": 0.5, "k": 3.0})
    assert smc.type == "smc"
    assert (smc.smc.kp, smc.smc.kd) == (2.0 * SMCSpec().kp, 0.5 * SMCSpec().kd)
    assert smc.smc.k == [3.0 * v for v in SMCSpec().k]
    assert smc.smc.lead_zero == sc.controller.smc.lead_zero


def test_the_verdict_is_the_run_flown_directly_and_the_rules_of_the_spec() -> None:
    text = sw.scenario_text("step-response")
    sc = load_scenario("step-response")
    for scales in (ONE, {"q_integral": 10.0, "q_velocity": 1.0, "q_position": 1.0}):
        verdict = tn.judge(text, "step-response", "lqr", scales)
        m = summarize(run(sc.replace(controller=tn.tuned_controller(sc, "lqr", scales)))).swarm
        assert verdict.settling_time_s == m.settling_time_s
        assert verdict.max_overshoot_pct == m.max_overshoot_pct
        assert verdict.feasible == (m.max_overshoot_pct <= tn.MAX_OVERSHOOT_PCT
                                    and m.collisions == 0 and m.crashed == 0)  # fmt: skip
    # Ten times the integral weight overshoots past 2 %: out, and the verdict says why.
    assert not verdict.feasible and verdict.failed == "overshoot over 2 %"


def test_the_grid_sampler_is_the_tuning_script_s_27_points(client: Any, tmp_path: Path) -> None:
    study = tn.tune("step-response", "lqr", 100, tmp_path / "s.journal", client, "grid")
    points = sorted(tuple(t.params[k] for k in ONE) for t in study.trials)
    assert points == sorted(itertools.product(tn.GRID, repeat=3))
    best = tn.best_feasible(study)
    feasible = [t for t in study.trials if all(v <= 0 for v in t.user_attrs["violations"])]
    assert best is not None and best.value == min(t.value for t in feasible)


def test_a_study_run_again_goes_on_where_it_stopped(client: Any, tmp_path: Path) -> None:
    path = tmp_path / "s.journal"
    first = tn.tune("step-response", "lqr", 3, path, client, "random", seed=1)
    kept = [t.params for t in first.trials]
    again = tn.tune("step-response", "lqr", 5, path, client, "random", seed=1)
    assert len(again.trials) == 5 and [t.params for t in again.trials[:3]] == kept


def test_the_best_gains_are_a_scenario_file_with_the_file_s_cases(tmp_path: Path) -> None:
    scales = {"q_integral": 2.0, "q_velocity": 0.5, "q_position": 3.0}
    target = tn.write_tuned("hierarchical-formation", "lqr", scales, tmp_path / "t.toml")
    tuned = load_scenario(str(target))
    assert tuned.cases == load_scenario("hierarchical-formation").cases
    want = tn.tuned_controller(load_scenario("hierarchical-formation"), "lqr", scales)
    assert tuned.controller.type == "lqr"
    np.testing.assert_array_equal(tuned.controller.lqr.q_state, want.lqr.q_state)
    np.testing.assert_array_equal(tuned.controller.lqr.q_integral, want.lqr.q_integral)


def test_a_setting_is_laid_over_the_tuned_file_and_names_its_own_study(tmp_path: Path) -> None:
    from formflight.studies.sweep import parse_setting

    literal = [parse_setting('controller.lqr.integral_error="setpoint"')]
    target = tn.write_tuned("hierarchical-formation", "lqr", ONE, tmp_path / "t.toml", literal)
    tuned = load_scenario(str(target))
    assert tuned.controller.lqr.integral_error == "setpoint"
    assert tn.study_name("hierarchical-formation", "lqr", "tpe", literal) != tn.study_name(
        "hierarchical-formation", "lqr", "tpe"
    )
    with pytest.raises(InvalidArgumentError, match="one value"):
        tn.tuned_text("hierarchical-formation", [parse_setting("formation.max_speed=1,2")])
