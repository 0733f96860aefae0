"""``formflight bench --communication lossy`` flies the formation it says, twice: the same
drones over perfect links (no table) and over the lossy, delayed links of its table."""

from __future__ import annotations

import math

import numpy as np

from formflight.planning.hierarchy import tree_from_drones
from formflight.simulation.messages import link_settings
from formflight.studies.bench import formation_scenario
from tests.io.scenario_equal import scenario_differences

N = 60  # a 8 x 8 grid less four: rings up to the corners, a few levels deep
SPACING = 2.0  # m, as the bench says


def test_the_two_runs_fly_the_same_drones_and_only_one_has_links() -> None:
    perfect = formation_scenario(N, 1.0, lossy=False)
    lossy = formation_scenario(N, 1.0, lossy=True)
    # Everything but the name and the [communication] table is the same.
    assert sorted(scenario_differences(perfect, lossy)) == ["communication", "name"]
    assert perfect.communication is None and lossy.communication is not None
    assert link_settings(perfect).perfect and not link_settings(lossy).perfect
    assert perfect.n_drones == lossy.n_drones == N


def test_the_lossy_table_is_the_one_documented() -> None:
    comm = formation_scenario(N, 1.0, lossy=True).communication
    assert comm is not None
    # The values docs/communication.md states for the bench: 30 ms delay, 30 ms jitter,
    # 10 % loss, bursts of 1 / p_good = 4 packets, delivery falling from 2 to 3 spacings.
    assert (comm.delay, comm.jitter, comm.loss) == (0.03, 0.03, 0.1)
    assert comm.burst is not None
    assert (comm.burst.p_bad, comm.burst.p_good, comm.burst.loss_bad) == (0.02, 0.25, 1.0)
    assert (comm.range_soft, comm.range) == (2 * SPACING, 3 * SPACING)


def test_the_formation_is_a_tight_tree_in_rings_one_spacing_wide() -> None:
    sc = formation_scenario(N, 1.0, lossy=False)
    assert sc.formation is not None and sc.formation.coupling == "tight"
    tree = tree_from_drones(sc.drones, sc.formation.coupling)
    slots = tree.formation_offsets()
    # Level k holds the slots between k - 1 and k spacings from the leader's (the
    # definition of the rings), so a parent is at most a diagonal away and within the
    # radio's soft range: the range thins the tree's links, it cannot cut them.
    ring = np.ceil(np.linalg.norm(slots, axis=1) / SPACING - 1e-9)
    assert np.array_equal(tree.depth(), ring)
    child = np.flatnonzero(tree.parent >= 0)
    to_parent = np.linalg.norm(slots[child] - slots[tree.parent[child]], axis=1)
    assert to_parent.max() <= math.sqrt(2) * SPACING + 1e-9
    # A square grid 2 m apart, flat at 5 m, every drone starting in its slot.
    start = np.array([d.initial_position for d in sc.drones])
    assert np.allclose(start - start[tree.root], slots) and np.all(start[:, 2] == 5.0)
    # The leader's mission is the grid bench's: hold its start, step (1, 1, 1) m at 0.2 s.
    leader = sc.drones[tree.root]
    assert leader.waypoint_times.tolist() == [0.0, 0.2]
    assert leader.waypoint_setpoints[:, :3].tolist() == [[0.0, 0.0, 5.0], [1.0, 1.0, 6.0]]
