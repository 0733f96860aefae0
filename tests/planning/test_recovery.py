"""Bottom-up reformation: shortest path over the formation graph, rewiring, falling drone."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.sparse import csr_matrix

from formflight.dynamics import layout as L
from formflight.io.scenario import load_scenario
from formflight.planning.base import Inbox
from formflight.planning.hierarchy import (
    DETACHED,
    FormationTree,
    HierarchyPlanner,
    tree_from_drones,
    tree_from_ids,
)
from formflight.planning.recovery import (
    SLOT_MOVE,
    SlotMove,
    formation_graph,
    move_detail,
    parse_move,
    reform,
    shortest_path_to_leaf,
)
from formflight.result import Event

# Root R; A (1 m from R) leads a1 (3 m from A) and a2 (4 m); B (2 m from R) leads b1
# (1.5 m), which leads c1 (1 m). By hand, from R the leaves cost a1 1 + 3 = 4,
# a2 1 + 4 = 5, c1 2 + 1.5 + 1 = 4.5: the path is R, A, a1.
IDS = ["R", "A", "B", "a1", "a2", "b1", "c1"]
PARENTS = [None, "R", "R", "A", "A", "B", "b1"]
OFFSETS = [
    None,
    [1.0, 0.0, 0.0],
    [0.0, 2.0, 0.0],
    [3.0, 0.0, 0.0],
    [0.0, 0.0, 4.0],
    [0.0, 1.5, 0.0],
    [1.0, 0.0, 0.0],
]


def _tree() -> FormationTree:
    return tree_from_ids(IDS, PARENTS, OFFSETS, ["tight"] * len(IDS))


def _names(path: list[int]) -> list[str]:
    return [IDS[i] for i in path]


def test_shortest_path_on_a_hand_checked_formation_graph() -> None:
    graph = formation_graph(_tree())
    # The edge costs are the slot distances, the offsets' lengths.
    assert graph[IDS.index("A"), IDS.index("a2")] == pytest.approx(4.0)
    assert _names(shortest_path_to_leaf(graph, IDS.index("R"))) == ["R", "A", "a1"]  # 1 + 3
    assert _names(shortest_path_to_leaf(graph, IDS.index("A"))) == ["A", "a1"]  # 3 < 4
    assert _names(shortest_path_to_leaf(graph, IDS.index("B"))) == ["B", "b1", "c1"]
    assert _names(shortest_path_to_leaf(graph, IDS.index("a2"))) == ["a2"]  # a leaf


def test_the_cheapest_path_is_not_the_greedy_one() -> None:
    # A DAG where the cheaper first step leads to the dearer leaf: 0->1 (1) ->3 (10);
    # 0->2 (2) ->4 (2). Dijkstra must take 0, 2, 4 (cost 4, not 11).
    rows, cols, cost = [0, 1, 0, 2], [1, 3, 2, 4], [1.0, 10.0, 2.0, 2.0]
    graph = csr_matrix((cost, (rows, cols)), shape=(5, 5))
    assert shortest_path_to_leaf(graph, 0) == [0, 2, 4]


def test_the_path_is_the_least_cost_root_to_leaf_chain_by_brute_force() -> None:
    tree = tree_from_drones(load_scenario("hierarchical-formation").drones)
    graph = formation_graph(tree)
    rel = tree.formation_offsets()
    for source in range(tree.n_drones):
        # Every chain down from the source to a leaf, by walking parents up from each leaf.
        chains = []
        for leaf in np.flatnonzero(~np.isin(np.arange(tree.n_drones), tree.parent)):
            chain = [int(leaf)]
            while chain[-1] != source and tree.parent[chain[-1]] >= 0:
                chain.append(int(tree.parent[chain[-1]]))
            if chain[-1] == source:
                chains.append(chain[::-1])
        costs = [
            sum(np.linalg.norm(rel[a] - rel[b]) for a, b in itertools.pairwise(c)) for c in chains
        ]
        best = min(costs)
        path = shortest_path_to_leaf(graph, source)
        assert path in chains
        assert costs[chains.index(path)] == pytest.approx(best)


def _assert_valid(
    tree: FormationTree, old: FormationTree, failed: int, moves: list[SlotMove]
) -> None:
    n = tree.n_drones
    assert tree.parent[failed] == DETACHED
    assert not np.any(tree.parent == failed)  # the failed node has no children
    # Every drone in the formation reaches the root by its parents, without a cycle.
    root = tree.root
    for d in np.flatnonzero(tree.active):
        seen = {int(d)}
        while d != root:
            d = int(tree.parent[d])
            assert d >= 0 and d not in seen
            seen.add(d)
    assert np.count_nonzero(tree.active) == n - 1
    old_rel, new_rel = old.formation_offsets(), tree.formation_offsets()
    movers = {m.drone for m in moves}
    for d in range(n):
        if d == failed:
            continue
        if d in movers:
            m = next(m for m in moves if m.drone == d)
            assert m.slot_from == d  # it held its own slot: the first failure
            np.testing.assert_allclose(
                new_rel[d] - new_rel[root], old_rel[m.slot_to] - old_rel[old.root]
            )
        else:
            # Every other drone keeps its slot.
            np.testing.assert_allclose(new_rel[d] - new_rel[root], old_rel[d] - old_rel[old.root])


@pytest.mark.parametrize("failed", range(7))
def test_rewiring_keeps_a_valid_tree_on_the_hand_checked_graph(failed: int) -> None:
    old = _tree()
    path = shortest_path_to_leaf(formation_graph(old), failed)
    tree, moves = reform(old, failed)
    assert [m.drone for m in moves] == path[1:]  # each moves one slot up the path
    assert [m.slot_to for m in moves] == path[:-1]
    _assert_valid(tree, old, failed, moves)
    # The failed node's children re-attach to the drone that took its slot.
    for child in np.flatnonzero(old.parent == failed):
        if child != (path[1] if len(path) > 1 else -1):
            assert tree.parent[child] == path[1]


def test_subleader_and_leader_failure_of_the_ten_drone_hierarchy() -> None:
    sc = load_scenario("hierarchical-formation")
    ids = [d.id for d in sc.drones]
    old = tree_from_drones(sc.drones)
    tree, moves = reform(old, ids.index("S1"))
    # S1's leaves F1 and F2 are both sqrt(1 + 0.25) away: the lower index, F1, moves up.
    assert [(ids[m.drone], ids[m.slot_to]) for m in moves] == [("F1", "S1")]
    assert moves[0].distance == pytest.approx(np.sqrt(1.25))
    assert tree.parent[ids.index("F2")] == ids.index("F1")
    _assert_valid(tree, old, ids.index("S1"), moves)
    tree, moves = reform(old, ids.index("L"))
    # From L: S2 (1 m) then F3 (1 m) = 2 m beats S1/S3 (1.80 m) then a follower (1.12 m).
    assert [(ids[m.drone], ids[m.slot_to]) for m in moves] == [("S2", "L"), ("F3", "S2")]
    assert tree.root == ids.index("S2")
    assert {ids[c] for c in np.flatnonzero(tree.parent == ids.index("S2"))} == {"S1", "F3", "S3"}
    assert tree.parent[ids.index("F4")] == ids.index("F3")
    _assert_valid(tree, old, ids.index("L"), moves)


def test_a_second_failure_reforms_the_rewired_tree() -> None:
    old = _tree()
    once, _ = reform(old, IDS.index("A"))  # a1 takes A's slot
    twice, moves = reform(once, IDS.index("a1"))  # then a2 (its only child) takes it
    assert [(IDS[m.drone], IDS[m.slot_to]) for m in moves] == [("a2", "a1")]
    assert twice.parent[IDS.index("a2")] == IDS.index("R")
    assert np.count_nonzero(twice.active) == len(IDS) - 2


def test_slot_move_events_round_trip() -> None:
    move = SlotMove(4, 4, 1, 1.118034)
    names = ("L", "S1", "S2", "S3", "F1")
    event = Event(15.3, SLOT_MOVE, 4, move_detail(move, names))
    assert event.detail == "slot F1 -> S1, 1.118034 m"
    assert parse_move(event, names) == move
    spaced = ("lead one", "sub leader", "c")  # ids may hold spaces
    move = SlotMove(2, 1, 0, 2.5)
    assert parse_move(Event(1.0, SLOT_MOVE, 2, move_detail(move, spaced)), spaced) == move


def _states(pos: np.ndarray) -> np.ndarray:
    x = np.zeros((pos.shape[0], L.N_STATE))
    x[:, L.POS] = pos
    return x


class _Fixed:
    def __init__(self, rows: np.ndarray) -> None:
        self.rows = rows

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        return self.rows


def test_setpoints_keep_out_of_the_cylinder_below_a_falling_drone() -> None:
    # Leader at the origin, follower f due to move to 2 m in x; a detached drone falls
    # at x = 1.0, right on f's way. f waits at the cylinder's edge while the drone is
    # above it, then passes once it has fallen more than safe_distance below.
    safe = 0.5
    parent = np.array([-1, 0, DETACHED])
    offset = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    tree = FormationTree(parent, offset, np.array([True, True, True]))
    sp0 = np.array([[0.0, 0.0, 5.0, 0.0], [0.0, 0.6, 5.0, 0.0], [1.0, 0.0, 5.0, 0.0]])
    planner = HierarchyPlanner(tree, _Fixed(sp0), sp0, dt=0.05, max_speed=1.0, safe_distance=safe)
    sp = sp0
    waited = 0
    for k in range(200):
        falling_z = 5.0 - 0.5 * 9.81 * max(0.0, 0.05 * k - 2.0) ** 2  # waits 2 s, then drops
        pos = sp[:, :3].copy()
        pos[2] = [1.0, 0.0, max(falling_z, 0.0)]
        obstacle = pos[2]
        before = sp[1, :3].copy()
        sp = planner.setpoints(Inbox(0.05 * k, _states(pos)))
        waited += int(np.allclose(sp[1, :3], before) and not np.allclose(before, [2, 0, 5]))
        radial = np.linalg.norm(sp[1, :2] - obstacle[:2])
        assert radial >= safe - 1e-9 or sp[1, 2] >= obstacle[2] + safe
    np.testing.assert_allclose(sp[1, :3], [2.0, 0.0, 5.0])
    assert waited > 0  # the straight line (0, 0.6) -> (2, 0) passes 0.3 m from the drone


def test_a_setpoint_inside_the_cylinder_moves_straight_out() -> None:
    parent = np.array([-1, 0, DETACHED])
    offset = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, 0.0]])
    tree = FormationTree(parent, offset, np.array([True, True, True]))
    # The follower hovers 1 m below its leader; the detached drone is right above it.
    sp0 = np.array([[0.0, 0.0, 5.0, 0.0], [0.0, 0.0, 4.0, 0.0], [0.1, 0.0, 4.5, 0.0]])
    planner = HierarchyPlanner(tree, _Fixed(sp0), sp0, dt=0.05, max_speed=1.0, safe_distance=0.8)
    sp = planner.setpoints(Inbox(0.0, _states(sp0[:, :3])))
    np.testing.assert_allclose(sp[1, :3], [-0.05, 0.0, 4.0])  # one travel step away, level
    np.testing.assert_allclose(sp[0, :3], [-0.05, 0.0, 5.0])  # the leader is inside too
