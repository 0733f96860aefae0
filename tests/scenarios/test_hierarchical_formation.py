"""The hierarchical-formation scenario: every case flies without a collision."""

from __future__ import annotations

import numpy as np
import pytest

from formflight.io.scenario import load_scenario
from formflight.metrics import summarize
from formflight.planning.hierarchy import tree_from_drones
from formflight.result import FLYING
from formflight.simulation import run


def test_the_tree_is_leader_three_subleaders_six_followers_one_metre_apart() -> None:
    sc = load_scenario("hierarchical-formation")
    tree = tree_from_drones(sc.drones)
    assert [lv.size for lv in tree.levels()] == [1, 3, 6]
    rel = tree.formation_offsets()
    d = np.linalg.norm(rel[:, None] - rel[None], axis=-1)[np.triu_indices(10, 1)]
    assert d.min() == pytest.approx(1.0)
    # The drones start on their slots.
    start = np.array([dr.initial_position for dr in sc.drones])
    np.testing.assert_allclose(start - start[0], rel)


@pytest.mark.parametrize("controller", ["lqr", "smc"])
@pytest.mark.parametrize("case", ["nominal", "mismatch", "disturbance"])
def test_every_case_flies_without_a_collision(case: str, controller: str) -> None:
    sc = load_scenario("hierarchical-formation", case)
    result = run(sc, controller=controller)
    m = summarize(result).swarm
    assert m.collisions == 0
    assert m.min_separation_m > m.collision_distance_m
    assert np.all(result.status == FLYING)
    if case == "mismatch":
        masses = [p.mass for p in result.plant]
        assert 0.6 <= min(masses) and max(masses) <= 1.6
    if controller == "smc" and case == "disturbance":
        # No integral action: a steady wind F leaves the PD offset |F| / (m kp G(0)),
        # with the lead's DC gain G(0) = z / p.
        smc = sc.controller.smc
        wind = np.hypot(0.6, 0.3)
        expected = wind / (0.8 * smc.kp * smc.lead_zero / smc.lead_pole)
        final = np.linalg.norm(result.positions[-1] - result.position_setpoints[-1], axis=1)
        np.testing.assert_allclose(final, expected, rtol=0.05)
    else:
        assert m.max_final_error_m < 0.05
