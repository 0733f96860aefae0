"""Hierarchical leader-follower formations with safe travel distance (Publication II).

A formation is a tree: the leader at the root, sub-leaders below it, followers
below them, any depth. Each follower holds an offset to its parent and is
either *tightly coupled* (its target is its parent's measured position plus
the offset) or *loosely coupled* (its parent's setpoint plus the offset).

Every drone decides from its own inbox: its parent's broadcast position and
setpoint. Messages are ideal and instantaneous, so a tick resolves the tree
level by level, each level reading what the level above just published; the
step is written over arrays of drones, one row per drone, so 10,000 drones
cost no more interpreter time than 10.

The safe travel distance rule is ours (the thesis names it, the papers do not
define it here):

1. **Travel speed.** A setpoint moves towards its target by at most
   ``max_speed * dt`` per tick, so a waypoint step becomes a ramp.
2. **Separation guard.** The moved setpoints are checked pairwise; where two
   would come closer than ``safe_distance``, the drone lower in the tree
   (deeper level, then later in the list) keeps its previous setpoint for this
   tick, and if the pair still conflicts the other one waits too. Setpoints
   that start at least ``safe_distance`` apart stay so for the whole run.
3. **Start order.** A loosely coupled follower starts towards a new target
   only after its parent has travelled ``safe_distance`` from where it stood
   when the parent's own target last jumped (more than one travel step), or
   once the parent has arrived. A tightly coupled follower gets this order by
   trailing its parent's measured position.

With tracking errors smaller than ``safe_distance`` minus the collision
distance, the drones themselves stay apart; every run measures the minimum
separation to show it.

After an engine failure (Publication IV, ``planning.recovery``) the failed
drone is *detached* from the tree (parent ``DETACHED``) and the tree is rewired
with ``HierarchyPlanner.rewire``. Two rules of ours then apply:

4. **Falling drone.** A detached drone's measured position is an obstacle: the
   vertical cylinder of radius ``safe_distance`` around it, from the ground up
   to ``safe_distance`` above it. A setpoint move that would enter it is held,
   and a setpoint already inside moves horizontally straight out of it by one
   travel step per tick, so no drone waits or passes below a falling one.
5. **Slot moves.** While a drone travels to a new slot its children aim at
   that slot (its target), not at its measured position, so they keep their
   own slots instead of being dragged along the transfer.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from scipy.spatial import cKDTree

from formflight.dynamics import layout as L
from formflight.errors import InvalidArgumentError
from formflight.planning.base import NO_LINKS, Inbox, Links, Planner

if TYPE_CHECKING:
    from formflight.result import Event

# Parent index of a drone that is out of the formation (failed).
DETACHED = -2


@dataclass(frozen=True)
class Formation:
    """A formation shape as data: named slots and their positions relative to the leader.

    Attributes
    ----------
    names : tuple of str
        Slot names (drone ids in a scenario).
    positions : ndarray (K, 3)
        Slot positions relative to the leader's slot [m; world].
    """

    names: tuple[str, ...]
    positions: np.ndarray

    def slot(self, name: str) -> np.ndarray:
        """Position of one slot ``(3,)`` [m]."""
        return self.positions[self.names.index(name)]


@dataclass(frozen=True)
class FormationTree:
    """A leader-follower tree.

    Attributes
    ----------
    parent : ndarray (N,) of int
        Index of each drone's parent, -1 for the leader, ``DETACHED`` (-2) for
        a drone out of the formation (failed).
    offset : ndarray (N, 3)
        Position of each drone relative to its parent [m; world]; the leader's
        row is unused.
    tight : ndarray (N,) of bool
        True for tightly coupled (parent's measured position), False for
        loosely coupled (parent's setpoint).
    """

    parent: np.ndarray
    offset: np.ndarray
    tight: np.ndarray

    def __post_init__(self) -> None:
        n = self.parent.shape[0]
        roots = np.flatnonzero(self.parent == -1)
        if roots.size != 1:
            raise InvalidArgumentError(f"a formation tree has exactly one leader, got {roots.size}")
        bad = (self.parent >= n) | (self.parent < DETACHED) | (self.parent == np.arange(n))
        if np.any(bad):
            raise InvalidArgumentError(
                "a parent index is out of range or a drone is its own parent"
            )
        if np.any(np.isin(self.parent, np.flatnonzero(self.parent == DETACHED))):
            raise InvalidArgumentError("a detached (failed) drone still has children")
        if sum(lv.size for lv in self.levels()) != np.count_nonzero(self.active):
            raise InvalidArgumentError("the parent links contain a cycle")

    @property
    def n_drones(self) -> int:
        """Number of drones N."""
        return int(self.parent.shape[0])

    @property
    def active(self) -> np.ndarray:
        """``(N,)`` bool: the drones in the formation (not detached)."""
        return self.parent != DETACHED

    @property
    def root(self) -> int:
        """Index of the leader."""
        return int(np.flatnonzero(self.parent == -1)[0])

    def depth(self) -> np.ndarray:
        """Level of every drone in the tree, ``(N,)``: 0 for the leader, -1 if detached."""
        depth = np.full(self.n_drones, -1)
        for k, members in enumerate(self.levels()):
            depth[members] = k
        return depth

    def levels(self) -> list[np.ndarray]:
        """Drone indices per level, root first (detached drones are in none)."""
        out = [np.flatnonzero(self.parent == -1)]
        seen = out[0].size
        while seen < np.count_nonzero(self.active):
            nxt = np.flatnonzero(np.isin(self.parent, out[-1]))
            if nxt.size == 0:
                break  # the rest is unreachable: a cycle
            out.append(nxt)
            seen += nxt.size
        return out

    def formation(self, names: Sequence[str]) -> Formation:
        """The shape this tree flies, with ``names`` for its slots."""
        return Formation(tuple(names), self.formation_offsets())

    def formation_offsets(self) -> np.ndarray:
        """Position of each drone relative to the leader ``(N, 3)``, offsets composed.

        Rows of detached drones are zero.
        """
        rel = np.zeros((self.n_drones, 3))
        for members in self.levels()[1:]:
            rel[members] = rel[self.parent[members]] + self.offset[members]
        return rel


def tree_from_formation(
    formation: Formation, parents: dict[str, str], coupling: str = "tight"
) -> FormationTree:
    """A tree over a formation's slots: ``parents`` maps each follower slot to its parent's.

    The offsets are the differences of slot positions, so the tree flies the shape.
    """
    names = list(formation.names)
    pos = formation.positions
    parent_names = [parents.get(n) for n in names]
    offsets = [
        None if p is None else pos[names.index(n)] - pos[names.index(p)]
        for n, p in zip(names, parent_names, strict=True)
    ]
    return tree_from_ids(names, parent_names, offsets, [coupling] * len(names))


class _Member(Protocol):
    """What a tree needs of a drone (a scenario's ``DroneSetup`` has it)."""

    @property
    def id(self) -> str: ...

    @property
    def parent(self) -> str | None: ...

    @property
    def offset(self) -> np.ndarray | None: ...


def tree_from_drones(drones: Sequence[_Member], coupling: str = "tight") -> FormationTree:
    """The tree of a scenario's drones: each names its parent and its offset."""
    return tree_from_ids(
        [d.id for d in drones],
        [d.parent for d in drones],
        [d.offset for d in drones],
        [coupling] * len(drones),
    )


def tree_from_ids(
    ids: Sequence[str],
    parents: Sequence[str | None],
    offsets: Sequence[Sequence[float] | np.ndarray | None],
    coupling: Sequence[str],
) -> FormationTree:
    """Build a tree from drone ids, parent ids (None for the leader), offsets and couplings."""
    index = {name: i for i, name in enumerate(ids)}
    parent = np.array([-1 if p is None else index[p] for p in parents], dtype=np.int64)
    offset = np.array([[0.0, 0.0, 0.0] if o is None else list(o) for o in offsets], dtype=float)
    tight = np.array([c == "tight" for c in coupling], dtype=bool)
    return FormationTree(parent, offset, tight)


def conflicts(points: np.ndarray, distance: float) -> np.ndarray:
    """Pairs ``(K, 2)`` of rows of ``points`` (N, 3) closer than ``distance``."""
    if points.shape[0] < 2:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = cKDTree(points).query_pairs(distance, output_type="ndarray")
    return np.asarray(pairs, dtype=np.int64).reshape(-1, 2)


class HierarchyPlanner:
    """Setpoints for a leader-follower tree under the safe travel distance rule.

    Parameters
    ----------
    tree : FormationTree
    leader_planner : Planner
        Gives the leader's target ``(N, 4)`` rows (only the leader's row is read),
        for example a ``WaypointPlanner``; its events are the hierarchy's.
    initial_setpoints : ndarray (N, 4)
        Setpoints at t = 0, ``[x, y, z, yaw]``; usually each drone's start.
    dt : float
        Planner period [s].
    max_speed : float
        Travel speed limit of a setpoint [m/s].
    safe_distance : float
        Least distance between any two setpoints [m].
    """

    def __init__(
        self,
        tree: FormationTree,
        leader_planner: Planner,
        initial_setpoints: np.ndarray,
        dt: float,
        max_speed: float,
        safe_distance: float,
    ) -> None:
        self._leader = leader_planner
        # The leader planner's row that holds the mission; a promoted leader flies it.
        self._mission = tree.root
        self._dt = dt
        self.max_speed = max_speed
        self.safe_distance = safe_distance
        self._sp = np.array(initial_setpoints, dtype=float)
        n = tree.n_drones
        # Where each drone stood when its target last moved, and that target.
        self._anchor = self._sp[:, :3].copy()
        self._target = self._sp[:, :3].copy()
        # Drones on their way to a new slot (rule 5).
        self._transit = np.zeros(n, dtype=bool)
        self.rewire(tree)

    @property
    def links(self) -> Links:
        """None: a follower reads its parent's broadcast from the inbox's ``own_state`` rows."""
        return NO_LINKS

    @property
    def events(self) -> Sequence[Event]:
        """The leader planner's decisions."""
        return self._leader.events

    def rewire(self, tree: FormationTree, movers: Sequence[int] = ()) -> None:
        """Fly ``tree`` from the next tick on; ``movers`` are drones sent to a new slot.

        The leader planner's mission row stays that of the first tree's leader,
        so a promoted leader takes over the mission.
        """
        self.tree = tree
        self._levels = tree.levels()
        n = tree.n_drones
        rank = np.lexsort((np.arange(n), tree.depth()))  # priority: level, then index
        self._priority = np.empty(n, dtype=np.int64)
        self._priority[rank] = np.arange(n)
        self._transit[list(movers)] = True

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        """One planner tick: targets down the tree, travel limit, separation guard."""
        tree = self.tree
        own_pos = L.pos(inbox.own_state)
        leader_row = self._leader.setpoints(inbox)
        prev = self._sp
        new = prev.copy()
        step = self.max_speed * self._dt
        for k, members in enumerate(self._levels):
            if k == 0:
                target = leader_row[[self._mission], :3]
                new[members, 3] = leader_row[self._mission, 3]
            else:
                par = tree.parent[members]
                # The parent's broadcast: its measured position, its setpoint just published,
                # or, while it travels to a new slot, that slot (rule 5).
                source = np.where(tree.tight[members, None], own_pos[par], new[par, :3])
                source = np.where(self._transit[par, None], self._target[par], source)
                target = source + tree.offset[members]
                new[members, 3] = new[par, 3]
                target = self._hold_until_parent_moved(members, par, own_pos, target)
            # A jump (a new waypoint upstream), not the smooth drift of a ramp.
            moved = np.linalg.norm(target - self._target[members], axis=1) > step + 1e-9
            self._anchor[members[moved]] = own_pos[members[moved]]
            self._target[members] = target
            delta = target - prev[members, :3]
            dist = np.linalg.norm(delta, axis=1, keepdims=True)
            scale = np.minimum(1.0, step / np.maximum(dist, 1e-12))
            new[members, :3] = prev[members, :3] + delta * scale
        for obstacle in own_pos[~tree.active]:
            new = self._clear_of_falling(prev, new, obstacle)
        self._sp = self._guard(prev, new)
        arrived = np.linalg.norm(self._sp[:, :3] - self._target, axis=1) < 1e-9
        self._transit &= ~arrived
        return self._sp.copy()

    def _hold_until_parent_moved(
        self, members: np.ndarray, par: np.ndarray, own_pos: np.ndarray, target: np.ndarray
    ) -> np.ndarray:
        """Keep a follower's old target until its parent has travelled the safe distance."""
        travelled = np.linalg.norm(own_pos[par] - self._anchor[par], axis=1)
        parent_settled = np.linalg.norm(self._target[par] - own_pos[par], axis=1) < 1e-3
        go = (travelled >= self.safe_distance) | parent_settled | self.tree.tight[members]
        return np.where(go[:, None], target, self._target[members])

    def _guard(self, prev: np.ndarray, new: np.ndarray) -> np.ndarray:
        """Hold moves that would bring two setpoints closer than the safe distance."""
        out = new.copy()
        ids = np.flatnonzero(self.tree.active)  # a detached drone's setpoint means nothing
        for _ in range(3):
            pairs = ids[conflicts(out[ids, :3], self.safe_distance)]
            if pairs.size == 0:
                return out
            a, b = pairs[:, 0], pairs[:, 1]
            lower = np.where(self._priority[a] > self._priority[b], a, b)
            out[lower, :3] = prev[lower, :3]
        # Still in conflict: every drone of a conflicting pair waits this tick, until
        # no pair conflicts (holding one drone can bring it into conflict with another
        # that moved, and a conflict left here would hold both for good). Setpoints
        # apart at the last tick are apart when all hold, so this ends.
        while True:
            pairs = ids[conflicts(out[ids, :3], self.safe_distance)].ravel()
            moved = pairs[np.any(out[pairs, :3] != prev[pairs, :3], axis=1)]
            if moved.size == 0:
                return out
            out[moved, :3] = prev[moved, :3]

    def _clear_of_falling(
        self, prev: np.ndarray, new: np.ndarray, obstacle: np.ndarray
    ) -> np.ndarray:
        """Rule 4: keep setpoints out of the cylinder below and around a falling drone."""
        r = self.safe_distance
        ids = np.flatnonzero(self.tree.active)

        def inside(sp: np.ndarray) -> np.ndarray:
            radial = np.linalg.norm(sp[:, :2] - obstacle[:2], axis=1)
            return (radial < r) & (sp[:, 2] < obstacle[2] + r)

        was_in = inside(prev[ids])
        out = new.copy()
        entering = ids[inside(new[ids]) & ~was_in]
        out[entering, :3] = prev[entering, :3]
        stuck = ids[was_in]
        away = prev[stuck, :2] - obstacle[:2]
        norm = np.linalg.norm(away, axis=1, keepdims=True)
        # Right below it there is no outward direction: take +x, any fixed choice will do.
        away = np.where(norm > 1e-9, away / np.maximum(norm, 1e-12), [1.0, 0.0])
        out[stuck, :2] = prev[stuck, :2] + self.max_speed * self._dt * away
        out[stuck, 2] = prev[stuck, 2]
        return out
