"""Leader-follower formations generated from a shape, a drone count and a tree rule.

A scenario's ``[formation]`` table can generate its drones instead of listing
them (``docs/formations.md``). The generator works in four steps, every rule
of which is ours (the thesis gives its one ten-drone layout, not a rule):

1. **Slots.** A shape family of ``planning.shapes`` (``line``, ``v``,
   ``grid``, ``ring``, ``hex``, ``cube``, ``shell``) gives ``count`` slots
   ``spacing`` apart, or the caller lists them (``slots``). The leader's slot
   is the wedge's apex for ``v``; for every other shape it is, among the
   lowest slots, the one nearest the vertical axis through the centroid (so
   no slot lies below the leader). The slots are then taken leader first and
   outwards, by distance from the leader's slot. Listed slots keep their
   order, the first being the leader's.
2. **Levels.** The ordered slots fill the tree's levels: sizes
   ``1, b, b^2, ...`` for a branching factor ``b`` (the last level takes what
   is left), or the sizes given (the thesis's ``1 + 3 + 6``).
3. **Parents.** ``breadth_first``: each drone of the level above takes the
   next ``c`` drones of its level in order, ``c = b`` for a branching factor
   (the breadth-first, heap-ordered tree, ``parent(i) = (i - 1) // b``) and
   ``c = ceil(m / p)`` for given sizes (``m`` drones under ``p`` parents).
   ``nearest``: each drone's parent is the nearest drone of the level above.
   Distances equal to within ``1e-9`` spacings are ties, broken towards the
   drone that comes first.
4. **Drones.** Ids ``d0, d1, ...`` in that order, or per-level names
   (``["L", "S", "F"]`` gives ``L``, ``S1``-``S3``, ``F1``-``F6``); each
   follower's offset is its slot minus its parent's; the drones start on the
   ground at the leader's start altitude, either right below their slots
   (``below``) or on a square ground grid ``spacing`` apart (``grid``), the
   leader at ``leader_start`` and the others in the same outward order over
   the grid's cells. ``below`` is the default for flat shapes and listed
   slots, ``grid`` for ``cube`` and ``shell``, whose slots stand above one
   another.

Everything is vectorised or uses a KD-tree, so 10,000 drones take
milliseconds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from formflight.errors import InvalidArgumentError
from formflight.planning.shapes import SHAPES

PARENT_RULES = ("breadth_first", "nearest")
STARTS = ("below", "grid")
# Shapes whose slots stand above one another: their drones cannot start right below them.
_STACKED = ("cube", "shell")
# Distances equal to within this many spacings are ties (lattice distances carry rounding).
_TIE = 1e-9
# Starts closer than this share of the spacing are refused: drones standing on each other.
_MIN_START_SHARE = 0.5


@dataclass(frozen=True)
class GeneratedFormation:
    """A formation's drones, generated: the tables a scenario would list.

    Attributes
    ----------
    ids : tuple of str
        Drone ids, leader first, level by level.
    parents : tuple of (str or None)
        Each drone's parent id; None for the leader.
    parent_index : ndarray (N,) of int
        The same as indices into ``ids``; -1 for the leader.
    level_sizes : tuple of int
        Drones per tree level, the leader's level (1) first.
    slots : ndarray (N, 3)
        Each drone's slot relative to the leader's [m; world].
    offsets : ndarray (N, 3)
        Each drone's slot relative to its parent's [m; world]; zero for the leader.
    initial_positions : ndarray (N, 3)
        Where each drone starts [m; world].
    """

    ids: tuple[str, ...]
    parents: tuple[str | None, ...]
    parent_index: np.ndarray
    level_sizes: tuple[int, ...]
    slots: np.ndarray
    offsets: np.ndarray
    initial_positions: np.ndarray

    @property
    def n_drones(self) -> int:
        """Number of drones N."""
        return len(self.ids)

    def drone_tables(self) -> list[dict[str, Any]]:
        """The drones as ``[[drones.list]]`` tables (``id``, ``parent``, ``offset``,
        ``initial_position``), ready for a scenario dict or file."""
        out: list[dict[str, Any]] = []
        for i, name in enumerate(self.ids):
            table: dict[str, Any] = {"id": name}
            if self.parents[i] is not None:
                table["parent"] = self.parents[i]
                table["offset"] = self.offsets[i].tolist()
            table["initial_position"] = self.initial_positions[i].tolist()
            out.append(table)
        return out


def generate_formation(
    shape: str | None = None,
    count: int | None = None,
    spacing: float | None = None,
    *,
    slots: Sequence[Sequence[float]] | np.ndarray | None = None,
    branching: int | None = None,
    levels: Sequence[int] | None = None,
    parent_rule: str = "breadth_first",
    level_names: Sequence[str] | None = None,
    start: str | None = None,
    leader_start: Sequence[float] = (0.0, 0.0, 0.0),
) -> GeneratedFormation:
    """Generate a leader-follower formation's drones (the rules: module docstring).

    Parameters
    ----------
    shape : {"line", "v", "grid", "ring", "hex", "cube", "shell"}, optional
        The shape family of ``planning.shapes``; or give ``slots``.
    count : int, optional
        Number of drones; with ``slots`` it defaults to (and must equal) their number.
    spacing : float
        Neighbour distance of the shape [m]; also the ground grid's pitch and
        the scale of the start check.
    slots : array_like (N, 3), optional
        Slots listed instead of a shape [m; world], the leader's first.
    branching : int, optional
        Children per drone of the breadth-first tree; or give ``levels``.
    levels : sequence of int, optional
        Drones per level, starting with 1 (the leader).
    parent_rule : {"breadth_first", "nearest"}
        How each level's drones choose their parents in the level above.
    level_names : sequence of str, optional
        Id prefix per level (the leader's is its whole id); default ids ``d0, d1, ...``.
    start : {"below", "grid"}, optional
        Where the drones start (default ``grid`` for ``cube`` and ``shell``, else ``below``).
    leader_start : sequence of 3 float
        The leader's initial position [m; world]; every drone starts at its altitude.

    Returns
    -------
    GeneratedFormation

    Raises
    ------
    InvalidArgumentError
        One line, its ``key`` the argument at fault (a ``[formation]`` key).

    Examples
    --------
    >>> f = generate_formation("line", 5, 1.0, branching=2)
    >>> f.ids, f.parents
    (('d0', 'd1', 'd2', 'd3', 'd4'), (None, 'd0', 'd0', 'd1', 'd1'))
    >>> f.offsets[1].tolist(), f.initial_positions[1].tolist()
    ([0.0, -1.0, 0.0], [0.0, -1.0, 0.0])
    """
    ordered, count, spacing = _ordered_slots(shape, count, spacing, slots)
    sizes = level_sizes(count, branching, levels)
    if parent_rule not in PARENT_RULES:
        raise InvalidArgumentError(
            f"{parent_rule!r} is not one of {', '.join(PARENT_RULES)}", key="parent_rule"
        )
    parent = _parents(ordered, sizes, parent_rule, branching, spacing)
    ids = _ids(sizes, level_names)
    offsets = ordered - ordered[np.maximum(parent, 0)]
    if start is None:
        start = "grid" if shape in _STACKED else "below"
    initial = _starts(ordered, ids, start, spacing, leader_start)
    for arr in (parent, ordered, offsets, initial):
        arr.flags.writeable = False
    return GeneratedFormation(
        ids=ids,
        parents=tuple(None if p < 0 else ids[p] for p in parent),
        parent_index=parent,
        level_sizes=sizes,
        slots=ordered,
        offsets=offsets,
        initial_positions=initial,
    )


def level_sizes(
    count: int, branching: int | None = None, levels: Sequence[int] | None = None
) -> tuple[int, ...]:
    """Drones per tree level from a branching factor or from given sizes.

    Raises
    ------
    InvalidArgumentError
        Neither or both given, or sizes that do not start with one leader or
        do not add up to ``count``.
    """
    if (branching is None) == (levels is None):
        raise InvalidArgumentError(
            "give either branching or levels (the tree rule), not "
            + ("neither" if branching is None else "both"),
            key="levels" if levels is not None else "branching",
        )
    if branching is not None:
        if isinstance(branching, bool) or not isinstance(branching, int) or branching < 1:
            raise InvalidArgumentError(
                f"must be a whole number >= 1, got {branching!r}", key="branching"
            )
        sizes, left, width = [], count, 1
        while left > 0:
            sizes.append(min(width, left))
            left -= sizes[-1]
            width *= branching
        return tuple(sizes)
    assert levels is not None
    sizes = [int(n) for n in levels]
    if not sizes or sizes[0] != 1:
        raise InvalidArgumentError(
            f"the first level is the leader alone, so it must be 1, got {list(levels)}",
            key="levels",
        )
    if any(n < 1 for n in sizes):
        raise InvalidArgumentError(f"every level needs a drone, got {list(levels)}", key="levels")
    if sum(sizes) != count:
        raise InvalidArgumentError(
            f"the sizes {list(levels)} add up to {sum(sizes)}, not count = {count}", key="levels"
        )
    return tuple(sizes)


def leader_slot(shape: str, points: np.ndarray, spacing: float) -> int:
    """Index of the leader's slot among a shape's ``points`` (N, 3) [m]: module docstring."""
    if shape == "v":
        return 0  # the apex
    z = points[:, 2]
    lowest = np.flatnonzero(z <= z.min() + _TIE * spacing)
    radial = np.hypot(*(points[lowest, :2] - points[:, :2].mean(axis=0)).T)
    return int(lowest[np.lexsort((lowest, _rounded(radial, spacing)))[0]])


def outward_order(points: np.ndarray, first: int, spacing: float) -> np.ndarray:
    """Indices of ``points`` (N, 3) by distance from ``points[first]``, ties by index."""
    dist = np.linalg.norm(points - points[first], axis=1)
    order = np.lexsort((np.arange(len(points)), _rounded(dist, spacing)))
    return np.asarray(order)


def _rounded(distance: np.ndarray, spacing: float) -> np.ndarray:
    return np.round(distance / (_TIE * spacing))


def _ordered_slots(
    shape: str | None,
    count: int | None,
    spacing: float | None,
    slots: Sequence[Sequence[float]] | np.ndarray | None,
) -> tuple[np.ndarray, int, float]:
    """The slots relative to the leader's, in tree order; the count and spacing checked."""
    if spacing is None or not (isinstance(spacing, int | float) and math.isfinite(spacing)):
        raise InvalidArgumentError(f"must be a finite number, got {spacing!r}", key="spacing")
    if not spacing > 0:
        raise InvalidArgumentError(f"must be positive, got {spacing!r}", key="spacing")
    spacing = float(spacing)
    if (shape is None) == (slots is None):
        raise InvalidArgumentError(
            "give either a shape or the slots, not " + ("neither" if shape is None else "both"),
            key="slots" if slots is not None else "shape",
        )
    if slots is not None:
        listed = np.array(slots, dtype=float)
        if listed.ndim != 2 or listed.shape[1] != 3 or listed.shape[0] < 1:
            raise InvalidArgumentError(
                f"must be a list of [x, y, z] positions, got shape {listed.shape}", key="slots"
            )
        if not np.all(np.isfinite(listed)):
            raise InvalidArgumentError("non-finite value", key="slots")
        if count is not None and count != listed.shape[0]:
            raise InvalidArgumentError(
                f"{count} drones, but {listed.shape[0]} slots are listed", key="count"
            )
        return listed - listed[0], listed.shape[0], spacing
    assert shape is not None
    if shape not in SHAPES:
        raise InvalidArgumentError(
            f"unknown shape {shape!r}; one of {', '.join(SHAPES)}", key="shape"
        )
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise InvalidArgumentError(f"must be a whole number >= 1, got {count!r}", key="count")
    points = SHAPES[shape](count, spacing)
    leader = leader_slot(shape, points, spacing)
    order = outward_order(points, leader, spacing)
    return points[order] - points[leader], count, spacing


def _parents(
    slots: np.ndarray, sizes: tuple[int, ...], rule: str, per_parent: int | None, spacing: float
) -> np.ndarray:
    """Each drone's parent index (-1 for the leader) under ``rule``."""
    parent = np.full(len(slots), -1, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(sizes)])
    for k in range(1, len(sizes)):
        above = np.arange(starts[k - 1], starts[k])
        here = np.arange(starts[k], starts[k + 1])
        if rule == "breadth_first":
            c = per_parent if per_parent is not None else math.ceil(here.size / above.size)
            parent[here] = above[np.arange(here.size) // c]
        else:
            parent[here] = above[_nearest(slots[above], slots[here], spacing)]
    return parent


def _nearest(candidates: np.ndarray, points: np.ndarray, spacing: float) -> np.ndarray:
    """For each of ``points``, the index of its nearest candidate, ties to the lowest index."""
    tree = cKDTree(candidates)
    k = min(8, len(candidates))
    dist, idx = tree.query(points, k=[*range(1, k + 1)])
    tied = dist <= dist[:, :1] + _TIE * spacing
    best = np.where(tied, idx, len(candidates)).min(axis=1)
    # Where all k nearest tie there may be more ties beyond them: ask for every one.
    crowded = np.flatnonzero(tied[:, -1]) if k < len(candidates) else np.zeros(0, dtype=int)
    for i in crowded:
        best[i] = min(tree.query_ball_point(points[i], dist[i, 0] + _TIE * spacing))
    return best.astype(np.int64)


def _ids(sizes: tuple[int, ...], level_names: Sequence[str] | None) -> tuple[str, ...]:
    if level_names is None:
        return tuple(f"d{i}" for i in range(sum(sizes)))
    names = list(level_names)
    if len(names) < len(sizes):
        raise InvalidArgumentError(
            f"{len(names)} names for a tree of {len(sizes)} levels", key="level_names"
        )
    if any(not isinstance(n, str) or not n for n in names):
        raise InvalidArgumentError("every name must be a non-empty string", key="level_names")
    ids = [names[0]]
    for k in range(1, len(sizes)):
        ids += [f"{names[k]}{j + 1}" for j in range(sizes[k])]
    seen: set[str] = set()
    for name in ids:
        if name in seen:
            raise InvalidArgumentError(f"the names make the id {name!r} twice", key="level_names")
        seen.add(name)
    return tuple(ids)


def _starts(
    slots: np.ndarray,
    ids: tuple[str, ...],
    start: str,
    spacing: float,
    leader_start: Sequence[float],
) -> np.ndarray:
    """Initial positions on the ground at the leader's start altitude (module docstring)."""
    origin = np.array(leader_start, dtype=float)
    if origin.shape != (3,) or not np.all(np.isfinite(origin)):
        raise InvalidArgumentError(
            f"must be a finite [x, y, z], got {list(leader_start)}", key="leader_start"
        )
    if start == "below":
        ground = slots.copy()
        ground[:, 2] = 0.0
    elif start == "grid":
        cells = SHAPES["grid"](len(slots), spacing)
        centre = leader_slot("grid", cells, spacing)
        ground = (cells - cells[centre])[outward_order(cells, centre, spacing)]
    else:
        raise InvalidArgumentError(f"{start!r} is not one of {', '.join(STARTS)}", key="start")
    initial = origin + ground
    initial[:, 2] = origin[2]
    if start == "below" and len(initial) > 1:
        pairs = cKDTree(initial).query_pairs(_MIN_START_SHARE * spacing, output_type="ndarray")
        if len(pairs):
            a, b = sorted(pairs[0])
            raise InvalidArgumentError(
                f"'below' puts {ids[a]} and {ids[b]} within {_MIN_START_SHARE:g} spacing of each "
                'other on the ground (their slots stand above one another); use start = "grid"',
                key="start",
            )
    return initial
