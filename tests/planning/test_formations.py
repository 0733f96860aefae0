"""Generated formations against hand-built slots, brute-force trees and the rules' errors."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest

from formflight.errors import InvalidArgumentError
from formflight.planning import shapes
from formflight.planning.formations import generate_formation, level_sizes
from formflight.planning.hierarchy import tree_from_ids

H = math.sqrt(0.5)  # cos 45 deg = sin 45 deg, the wedge's arms
R4 = 1.0 / (2.0 * math.sin(math.pi / 4))  # radius of a 4-ring with unit chord
S3 = math.sqrt(3.0) / 2.0

# Slots relative to the leader, in generated order, built by hand from each shape's rule.
HAND_BUILT = {
    # A row along y: the middle drone leads, then outwards, the -y one first on a tie.
    ("line", 5): [(0, 0, 0), (0, -1, 0), (0, 1, 0), (0, -2, 0), (0, 2, 0)],
    # Even count: the two middle drones tie for the lead; the first (-y) one wins.
    ("line", 4): [(0, 0, 0), (0, -1, 0), (0, 1, 0), (0, 2, 0)],
    # The apex leads; the left (+y) arm before the right at each distance.
    ("v", 5): [(0, 0, 0), (-H, H, 0), (-H, -H, 0), (-2 * H, 2 * H, 0), (-2 * H, -2 * H, 0)],
    # 3 x 3: the centre leads, then the four edge neighbours, then the corners.
    ("grid", 9): [
        (0, 0, 0), (0, -1, 0), (-1, 0, 0), (1, 0, 0), (0, 1, 0),
        (-1, -1, 0), (1, -1, 0), (-1, 1, 0), (1, 1, 0),
    ],
    # All ring slots tie as leader: the first (+x) leads; its two neighbours, then the far one.
    ("ring", 4): [(0, 0, 0), (-R4, R4, 0), (-R4, -R4, 0), (-2 * R4, 0, 0)],
    # The hexagon's centre leads; its six neighbours by angle from +x.
    ("hex", 7): [(0, 0, 0)]
    + [(math.cos(a), math.sin(a), 0) for a in np.arange(6) * math.pi / 3],
    # 2 x 2 x 2: the bottom layer's four tie as leader, the first wins; then by distance.
    ("cube", 8): [
        (0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1),
        (1, 1, 0), (1, 0, 1), (0, 1, 1), (1, 1, 1),
    ],
}  # fmt: skip


@pytest.mark.parametrize(("shape", "count"), sorted(HAND_BUILT))
@pytest.mark.parametrize("spacing", [1.0, 2.5])
def test_slots_are_the_hand_built_shape_leader_first_and_outwards(
    shape: str, count: int, spacing: float
) -> None:
    f = generate_formation(shape, count, spacing, branching=2)
    want = np.array(HAND_BUILT[(shape, count)], dtype=float) * spacing
    assert f.slots == pytest.approx(want, abs=1e-12)


@pytest.mark.parametrize("shape", sorted(shapes.SHAPES))
@pytest.mark.parametrize("count", [1, 2, 10, 50])
def test_no_slot_lies_below_the_leader_and_the_shape_is_kept(shape: str, count: int) -> None:
    f = generate_formation(shape, count, 1.5, branching=3)
    assert f.slots[0] == pytest.approx(np.zeros(3))
    assert f.slots[:, 2].min() >= -1e-12
    # The same point set as the shape family's, moved so the leader's slot is the origin.
    points = shapes.SHAPES[shape](count, 1.5)
    moved = np.sort(np.round(points - points.mean(axis=0), 9), axis=0)
    mine = np.sort(np.round(f.slots - f.slots.mean(axis=0), 9), axis=0)
    assert np.array_equal(moved, mine)


def _bfs_parents(n: int, b: int) -> list[int]:
    """The breadth-first tree by a queue: each parent in turn takes the next b drones."""
    parent = [-1] * n
    queue, nxt = deque([0]), 1
    while nxt < n:
        p = queue.popleft()
        for _ in range(b):
            if nxt < n:
                parent[nxt] = p
                queue.append(nxt)
                nxt += 1
    return parent


@pytest.mark.parametrize("b", [1, 2, 3, 7])
@pytest.mark.parametrize("n", [1, 2, 9, 30, 100])
def test_a_branching_factor_gives_the_breadth_first_tree(n: int, b: int) -> None:
    f = generate_formation("grid", n, 1.0, branching=b)
    assert f.parent_index.tolist() == _bfs_parents(n, b)
    assert f.parents == tuple(None if p < 0 else f.ids[p] for p in _bfs_parents(n, b))
    tree = tree_from_ids(f.ids, f.parents, f.offsets, ["tight"] * n)
    assert tuple(lv.size for lv in tree.levels()) == f.level_sizes


def test_level_sizes_from_a_branching_factor_and_given() -> None:
    assert level_sizes(30, branching=3) == (1, 3, 9, 17)
    assert level_sizes(40, branching=3) == (1, 3, 9, 27)
    assert level_sizes(4, branching=1) == (1, 1, 1, 1)
    assert level_sizes(10, levels=[1, 3, 6]) == (1, 3, 6)


@pytest.mark.parametrize("levels", [[1, 3, 6], [1, 4, 5], [1, 2, 2, 5], [1, 9]])
def test_given_levels_share_their_drones_evenly_and_in_order(levels: list[int]) -> None:
    n = sum(levels)
    f = generate_formation("hex", n, 1.0, levels=levels)
    assert f.level_sizes == tuple(levels)
    start = np.cumsum([0, *levels])
    for k in range(1, len(levels)):
        above = list(range(start[k - 1], start[k]))
        here = f.parent_index[start[k] : start[k + 1]].tolist()
        per = math.ceil(levels[k] / levels[k - 1])
        # Contiguous runs of at most `per` children, parents in order.
        assert here == sorted(here) and set(here) <= set(above)
        assert max(here.count(p) for p in set(here)) <= per
        assert here == [above[j // per] for j in range(levels[k])]


def _brute_nearest(slots: np.ndarray, sizes: tuple[int, ...], spacing: float) -> list[int]:
    """Each drone's nearest drone of the level above, by every distance; ties to the first."""
    parent = [-1]
    start = np.cumsum([0, *sizes])
    for k in range(1, len(sizes)):
        for i in range(start[k], start[k + 1]):
            best, best_d = -1, math.inf
            for j in range(start[k - 1], start[k]):
                d = math.dist(slots[i], slots[j])
                if d < best_d - 1e-9 * spacing:
                    best, best_d = j, d
            parent.append(best)
    return parent


@pytest.mark.parametrize(
    ("shape", "count"),
    [("grid", 49), ("hex", 37), ("cube", 27), ("shell", 50), ("ring", 12), ("v", 9), ("line", 8)],
)
@pytest.mark.parametrize("rule", [{"branching": 3}, {"branching": 5}, {"levels": "thirds"}])
def test_nearest_parent_is_the_brute_force_nearest_of_the_level_above(
    shape: str, count: int, rule: dict
) -> None:
    if rule.get("levels") == "thirds":
        rest = count - 1
        rule = {"levels": [1, rest // 3, rest - rest // 3]} if rest >= 3 else {"branching": 2}
    f = generate_formation(shape, count, 1.5, parent_rule="nearest", **rule)
    assert f.parent_index.tolist() == _brute_nearest(f.slots, f.level_sizes, 1.5)


def test_nearest_parent_over_random_slots() -> None:
    rng = np.random.default_rng(3)
    slots = rng.uniform(-20, 20, size=(200, 3))
    f = generate_formation(
        slots=slots, spacing=1.0, branching=4, parent_rule="nearest", start="grid"
    )
    assert f.parent_index.tolist() == _brute_nearest(f.slots, f.level_sizes, 1.0)


@pytest.mark.parametrize("shape", sorted(shapes.SHAPES))
def test_offsets_compose_down_the_tree_to_the_slots(shape: str) -> None:
    f = generate_formation(shape, 40, 1.2, branching=3, parent_rule="nearest")
    tree = tree_from_ids(f.ids, f.parents, f.offsets, ["tight"] * 40)
    assert tree.formation_offsets() == pytest.approx(f.slots, abs=1e-12)


THESIS_SLOTS = [
    [0.0, 0.0, 0.0], [-1.0, 1.5, 0.0], [-1.0, 0.0, 0.0], [-1.0, -1.5, 0.0],
    [-2.0, 2.0, 0.0], [-2.0, 1.0, 0.0], [-2.0, 0.0, 0.0], [-3.0, 0.0, 0.0],
    [-2.0, -1.0, 0.0], [-2.0, -2.0, 0.0],
]  # fmt: skip


@pytest.mark.parametrize("rule", ["breadth_first", "nearest"])
def test_the_thesis_tree_from_its_slots_and_levels(rule: str) -> None:
    f = generate_formation(
        slots=THESIS_SLOTS, spacing=1.0, levels=[1, 3, 6], parent_rule=rule,
        level_names=["L", "S", "F"],
    )  # fmt: skip
    assert f.ids == ("L", "S1", "S2", "S3", "F1", "F2", "F3", "F4", "F5", "F6")
    assert f.parents == (None, "L", "L", "L", "S1", "S1", "S2", "S2", "S3", "S3")
    # The listed file's offsets, written by hand.
    assert f.offsets[1:].tolist() == [
        [-1.0, 1.5, 0.0], [-1.0, 0.0, 0.0], [-1.0, -1.5, 0.0],
        [-1.0, 0.5, 0.0], [-1.0, -0.5, 0.0], [-1.0, 0.0, 0.0],
        [-2.0, 0.0, 0.0], [-1.0, 0.5, 0.0], [-1.0, -0.5, 0.0],
    ]  # fmt: skip
    assert f.initial_positions.tolist() == THESIS_SLOTS


def test_below_starts_are_the_slots_on_the_ground_at_the_leader_start() -> None:
    f = generate_formation("hex", 19, 2.0, branching=6, leader_start=(5.0, -3.0, 0.5))
    assert f.initial_positions[:, :2] == pytest.approx(f.slots[:, :2] + [5.0, -3.0])
    assert np.all(f.initial_positions[:, 2] == 0.5)


@pytest.mark.parametrize("shape", ["cube", "shell"])
def test_stacked_shapes_start_on_a_ground_grid(shape: str) -> None:
    f = generate_formation(shape, 27, 1.5, branching=3, leader_start=(1.0, 2.0, 0.0))
    p = f.initial_positions
    assert p[0].tolist() == [1.0, 2.0, 0.0]
    assert np.all(p[:, 2] == 0.0)
    # A square lattice of pitch `spacing`: whole multiples of it from the leader, all distinct.
    cells = (p[:, :2] - p[0, :2]) / 1.5
    assert cells == pytest.approx(np.round(cells), abs=1e-12)
    assert len({tuple(c) for c in np.round(cells).astype(int).tolist()}) == 27
    # The 27 cells of a 6-column grid (ceil(sqrt(27)) = 6), the leader nearest its centre.
    assert np.ptp(np.round(cells[:, 0])) == 5 and np.ptp(np.round(cells[:, 1])) == 4
    # The outward order of the slots is kept: nearer cells for drones earlier in the tree.
    dist = np.linalg.norm(cells, axis=1)
    assert np.all(np.diff(np.round(dist, 9)) >= 0)


def test_drone_tables_are_scenario_drones() -> None:
    f = generate_formation("line", 3, 1.0, branching=2)
    assert f.drone_tables() == [
        {"id": "d0", "initial_position": [0.0, 0.0, 0.0]},
        {
            "id": "d1",
            "parent": "d0",
            "offset": [0.0, -1.0, 0.0],
            "initial_position": [0.0, -1.0, 0.0],
        },
        {
            "id": "d2",
            "parent": "d0",
            "offset": [0.0, 1.0, 0.0],
            "initial_position": [0.0, 1.0, 0.0],
        },
    ]


@pytest.mark.parametrize(
    ("kwargs", "key", "words"),
    [
        ({"shape": "star", "count": 5, "branching": 2}, "shape", "unknown shape"),
        ({"count": 5, "branching": 2}, "shape", "neither"),
        ({"shape": "grid", "slots": [[0, 0, 0]], "count": 1, "branching": 2}, "slots", "both"),
        ({"shape": "grid", "count": 0, "branching": 2}, "count", ">= 1"),
        ({"shape": "grid", "count": 5}, "branching", "neither"),
        ({"shape": "grid", "count": 5, "branching": 2, "levels": [1, 4]}, "levels", "both"),
        ({"shape": "grid", "count": 5, "branching": 0}, "branching", ">= 1"),
        ({"shape": "grid", "count": 10, "levels": [1, 3, 5]}, "levels", "add up to 9"),
        ({"shape": "grid", "count": 10, "levels": [2, 8]}, "levels", "must be 1"),
        ({"shape": "grid", "count": 10, "levels": [1, 0, 9]}, "levels", "needs a drone"),
        ({"slots": [[0, 0, 0], [1, 0, 0]], "count": 3, "branching": 2}, "count", "2 slots"),
        (
            {"shape": "grid", "count": 5, "branching": 2, "parent_rule": "x"},
            "parent_rule",
            "one of",
        ),
        ({"shape": "grid", "count": 5, "branching": 2, "start": "air"}, "start", "one of"),
        ({"shape": "cube", "count": 8, "branching": 2, "start": "below"}, "start", '"grid"'),
        (
            {"shape": "grid", "count": 5, "branching": 2, "level_names": ["L"]},
            "level_names",
            "3 levels",
        ),
        (
            {"shape": "grid", "count": 13, "levels": [1, 11, 1], "level_names": ["L", "S", "S1"]},
            "level_names",
            "'S11' twice",
        ),
    ],
)
def test_bad_arguments_name_the_key(kwargs: dict, key: str, words: str) -> None:
    kwargs.setdefault("spacing", 1.0)
    with pytest.raises(InvalidArgumentError) as info:
        generate_formation(**kwargs)
    assert info.value.key == key
    assert words in info.value.message


@pytest.mark.parametrize("spacing", [0.0, -1.0, math.nan, None])
def test_spacing_must_be_a_positive_number(spacing: float | None) -> None:
    with pytest.raises(InvalidArgumentError) as info:
        generate_formation("grid", 4, spacing, branching=2)
    assert info.value.key == "spacing"
