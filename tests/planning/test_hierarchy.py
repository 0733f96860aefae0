"""Leader-follower trees: offsets, coupling and the safe travel distance rule."""

from __future__ import annotations

import numpy as np
import pytest

from formflight.dynamics import layout as L
from formflight.planning.base import Inbox
from formflight.planning.hierarchy import (
    HierarchyPlanner,
    conflicts,
    tree_from_formation,
    tree_from_ids,
)

# Leader L, sub-leaders A and B, followers a1 (of A) and b1, b2 (of B); three levels.
IDS = ["L", "A", "B", "a1", "b1", "b2"]
PARENTS = [None, "L", "L", "A", "B", "B"]
OFFSETS = [
    None,
    [-1.0, 1.0, 0.0],
    [-1.0, -1.0, 0.0],
    [-1.0, 0.5, 0.2],
    [-1.0, -0.5, 0.0],
    [0.0, -1.0, 0.0],
]


class Fixed:
    """A leader planner that returns the same rows every tick."""

    def __init__(self, rows: np.ndarray) -> None:
        self.rows = rows

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        return self.rows


def _tree(coupling: str):
    return tree_from_ids(IDS, PARENTS, OFFSETS, [coupling] * len(IDS))


def _states(pos: np.ndarray) -> np.ndarray:
    x = np.zeros((pos.shape[0], L.N_STATE))
    x[:, L.POS] = pos
    return x


def test_offsets_compose_through_three_levels() -> None:
    rel = _tree("tight").formation_offsets()
    # Composed by hand: a1 = A + a1's offset, b2 = B + b2's offset.
    np.testing.assert_allclose(rel[IDS.index("a1")], [-2.0, 1.5, 0.2])
    np.testing.assert_allclose(rel[IDS.index("b2")], [-1.0, -2.0, 0.0])
    np.testing.assert_array_equal(_tree("tight").depth(), [0, 1, 1, 2, 2, 2])


def _planner(
    coupling: str, start: np.ndarray, leader_goal: np.ndarray, **kw: float
) -> HierarchyPlanner:
    sp0 = np.column_stack([start, np.zeros(len(IDS))])
    rows = sp0.copy()
    rows[0, :3] = leader_goal
    args = {"dt": 0.05, "max_speed": 1e6, "safe_distance": 1e-3} | kw
    return HierarchyPlanner(_tree(coupling), Fixed(rows), sp0, **args)


def test_tight_coupling_is_parent_measured_position_plus_offset() -> None:
    start = 5.0 + _tree("tight").formation_offsets()
    planner = _planner("tight", start, leader_goal=[5.0, 5.0, 5.0])
    measured = start + np.random.default_rng(0).normal(0.0, 0.05, start.shape)
    sp = planner.setpoints(Inbox(0.0, _states(measured)))
    tree = planner.tree
    for i in range(1, len(IDS)):
        np.testing.assert_allclose(sp[i, :3], measured[tree.parent[i]] + tree.offset[i])


def test_loose_coupling_is_parent_setpoint_plus_offset() -> None:
    start = 5.0 + _tree("loose").formation_offsets()
    goal = np.array([7.0, 4.0, 6.0])
    planner = _planner("loose", start, leader_goal=goal)
    measured = start + 0.3  # where the drones are does not matter
    sp = planner.setpoints(Inbox(0.0, _states(measured)))
    np.testing.assert_allclose(sp[0, :3], goal)
    np.testing.assert_allclose(sp[:, :3], goal + planner.tree.formation_offsets())


def test_travel_speed_limits_each_setpoint_step() -> None:
    start = 5.0 + _tree("loose").formation_offsets()
    planner = _planner(
        "loose", start, leader_goal=[15.0, 5.0, 5.0], max_speed=2.0, safe_distance=0.5
    )
    prev = np.column_stack([start, np.zeros(len(IDS))])
    for k in range(40):
        sp = planner.setpoints(Inbox(0.05 * k, _states(prev[:, :3])))
        assert np.all(np.linalg.norm(sp[:, :3] - prev[:, :3], axis=1) <= 2.0 * 0.05 + 1e-12)
        prev = sp
    assert prev[0, 0] == pytest.approx(5.0 + 2.0 * 0.05 * 40)


def test_guard_keeps_setpoints_apart_while_the_tree_turns() -> None:
    # The leader steps back through its own followers: the guard must hold them apart.
    tree = _tree("loose")
    start = 5.0 + tree.formation_offsets()
    safe = 0.8
    planner = _planner(
        "loose", start, leader_goal=[2.0, 5.0, 5.0], max_speed=1.5, safe_distance=safe
    )
    sp = np.column_stack([start, np.zeros(len(IDS))])
    assert conflicts(start, safe).size == 0
    for k in range(200):
        sp = planner.setpoints(Inbox(0.05 * k, _states(sp[:, :3])))
        d = np.linalg.norm(sp[:, None, :3] - sp[None, :, :3], axis=-1)
        assert d[np.triu_indices(len(IDS), 1)].min() >= safe - 1e-12


def test_a_cycle_or_two_leaders_is_rejected() -> None:
    with pytest.raises(ValueError, match="exactly one leader"):
        tree_from_ids(["a", "b"], [None, None], [None, None], ["tight", "tight"])
    with pytest.raises(ValueError, match="cycle|exactly one leader"):
        tree_from_ids(
            ["a", "b", "c"], [None, "c", "b"], [None, [1, 0, 0], [1, 0, 0]], ["tight"] * 3
        )


def test_a_formation_round_trips_through_its_tree() -> None:
    tree = _tree("tight")
    shape = tree.formation(IDS)
    np.testing.assert_allclose(shape.slot("b2"), [-1.0, -2.0, 0.0])
    again = tree_from_formation(shape, {c: p for c, p in zip(IDS, PARENTS, strict=True) if p})
    np.testing.assert_allclose(again.offset[1:], tree.offset[1:])
    np.testing.assert_array_equal(again.parent, tree.parent)
