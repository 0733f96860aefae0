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

from collections.abc import Generator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol, runtime_checkable

import numpy as np
from scipy.spatial import cKDTree

from formflight.dynamics import layout as L
from formflight.errors import InvalidArgumentError
from formflight.planning.base import Inbox, Links, Planner
from formflight.planning.detection import world_velocity
from formflight.planning.radio import IN_FORMATION, OUT, ContactRules, Heard, Radio

_EPS = 1e-9  # tick times are sums of floats

if TYPE_CHECKING:
    from formflight.result import Event

# Parent index of a drone that is out of the formation (failed).
DETACHED = -2


class Phase(NamedTuple):
    """A point in a planner tick where the drones' packets are exchanged (``tick``).

    ``moves`` (at ``"guard"``): every drone's move of this tick ``(N, 4)``, of which
    the owned rows are this host's. ``view`` (at ``"watch"``): what this host's
    drones hold of the drones they watch (``planning.recovery.View``).
    """

    name: str
    level: int = -1
    moves: np.ndarray | None = None
    view: Any = None
    flag: bool = False


def _all(rows: np.ndarray) -> np.ndarray:
    return rows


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


@runtime_checkable
class Reporting(Protocol):
    """A leader planner that needs one number from every drone, aggregated up the tree.

    Each drone computes ``report(inbox)[i]`` from what it measures itself, and sends
    up the largest of its own and its children's last reports; the leader's total is
    handed to ``reported`` before its ``setpoints`` are asked for.
    """

    def report(self, inbox: Inbox) -> np.ndarray: ...

    def reported(self, value: float) -> None: ...


class HierarchyPlanner:
    """Setpoints for a leader-follower tree under the safe travel distance rule.

    Every follower decides from the packets it holds (``planning.radio``): its
    parent's state, setpoint, target and anchor, as new as its link allows
    (docs/communication.md says how a follower acts on old news).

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
    rules : ContactRules, optional
        How drones act on old news; only read when links are not perfect.
    """

    def __init__(
        self,
        tree: FormationTree,
        leader_planner: Planner,
        initial_setpoints: np.ndarray,
        dt: float,
        max_speed: float,
        safe_distance: float,
        rules: ContactRules | None = None,
    ) -> None:
        self._leader = leader_planner
        # The leader planner's row that holds the mission; a promoted leader flies it.
        self._mission = tree.root
        self._dt = dt
        self.max_speed = max_speed
        self.safe_distance = safe_distance
        self.rules = rules or ContactRules()
        self._sp = np.array(initial_setpoints, dtype=float)
        n = tree.n_drones
        # Where each drone stood when its target last moved, and that target.
        self._anchor = self._sp[:, :3].copy()
        self._target = self._sp[:, :3].copy()
        # Drones on their way to a new slot (rule 5).
        self._transit = np.zeros(n, dtype=bool)
        # Contact: when each drone last heard its parent, whether it has left the
        # formation and since when, and the drones declared silent (and when).
        self._heard_at = np.zeros(n)
        self.status = np.full(n, IN_FORMATION, dtype=np.int64)
        self._out_since = np.full(n, np.inf)
        self._silent_at = np.full(n, np.nan)
        self._slots = tree.formation_offsets()  # the slots the neighbour links are drawn on
        self._neighbours = False
        self._now = 0.0
        self.rewire(tree)
        self._listened = self.links_version  # the links the first tick starts on

    @property
    def current(self) -> np.ndarray:
        """The setpoints of the last tick ``(N, 4)`` (a host reads its own drones' rows)."""
        return self._sp

    @property
    def levels(self) -> list[np.ndarray]:
        """The drones of each level of the tree flown, root first."""
        return self._levels

    @property
    def leader_reports(self) -> bool:
        """Whether the leader planner gathers a report up the tree (``Reporting``), which
        adds exchange phases to a tick before the levels."""
        return isinstance(self._leader, Reporting)

    @property
    def links(self) -> Links:
        """Parent to child and child to parent, falling drones to everyone, and neighbours.

        Neighbour links (drones whose slots lie within ``rules.neighbour_radius``) are
        listened to only when the links are not perfect: with perfect links every
        drone knows every setpoint of the tick.
        """
        return self._links

    @property
    def events(self) -> Sequence[Event]:
        """The leader planner's decisions."""
        return self._leader.events

    def rewire(self, tree: FormationTree, movers: Sequence[int] = (), silent: Sequence[int] = ()
               ) -> None:  # fmt: skip
        """Fly ``tree`` from the next tick on; ``movers`` are drones sent to a new slot.

        ``silent`` are drones detached because nothing is heard from them (their
        obstacle is predicted, rule 4). The leader planner's mission row stays that of
        the first tree's leader, so a promoted leader takes over the mission.
        """
        self.tree = tree
        self._levels = tree.levels()
        # Every follower, level by level, and its level: the batch of a tick whose links
        # hold no packet of the tick (``setpoints``).
        below = self._levels[1:]
        self._followers = np.concatenate(below) if below else np.zeros(0, dtype=np.int64)
        self._follower_level = np.repeat(np.arange(1, len(self._levels)), [m.size for m in below])
        n = tree.n_drones
        rank = np.lexsort((np.arange(n), tree.depth()))  # priority: level, then index
        self._priority = np.empty(n, dtype=np.int64)
        self._priority[rank] = np.arange(n)
        self._transit[list(movers)] = True
        self._silent_at[list(silent)] = self._now
        self._build_links()

    def listen_to_neighbours(self) -> None:
        """Links among neighbours too (each pair of slots within ``neighbour_radius``),
        as the planner listens when links are not perfect; once."""
        if not self._neighbours:
            self._neighbours = True
            self._build_links()

    def _build_links(self) -> None:
        tree = self.tree
        n = tree.n_drones
        child = np.flatnonzero(tree.parent >= 0)
        par = tree.parent[child]
        gone = np.flatnonzero(~tree.active)
        alive = np.flatnonzero(tree.active)
        parts_r = [child, par, np.tile(alive, gone.size)]
        parts_s = [par, child, np.repeat(gone, alive.size)]
        if self._neighbours:
            slots = self._slots[alive]
            near = conflicts(slots, self.rules.neighbour_radius)
            a, b = alive[near[:, 0]], alive[near[:, 1]]
            parts_r += [a, b]
            parts_s += [b, a]
        receiver, sender = np.concatenate(parts_r), np.concatenate(parts_s)
        self._links = Links(receiver, sender)
        self.links_version = getattr(self, "links_version", -1) + 1
        m = child.size
        self._down = np.full(n, -1, dtype=np.int64)  # row of each drone's link from its parent
        self._down[child] = np.arange(m)
        self._up = m + np.arange(m)  # rows child -> parent
        self.tree_rows = np.arange(2 * m)  # parent to child, then child to parent
        first_nb = 2 * m + gone.size * alive.size
        self._obstacle_rows = np.arange(2 * m, first_nb).reshape(gone.size, alive.size)
        nb = np.arange(first_nb, receiver.size)
        self._nb_rows = nb
        # Whoever listens to a drone watches it: its tree neighbours and, with links
        # that are not perfect, its neighbours.
        self.watch_rows = np.concatenate([self.tree_rows, nb])
        key = receiver[nb] * n + sender[nb]
        self._nb_order = np.argsort(key)
        self._nb_keys = key[self._nb_order]

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        """One planner tick: targets down the tree, travel limit, separation guard."""
        for _ in self.tick(inbox):
            pass
        return self._sp.copy()

    def tick(self, inbox: Inbox, owned: np.ndarray | None = None) -> Generator[Phase, Any, None]:
        """``setpoints`` in the phases in which the drones exchange packets within a tick.

        Every drone acts on its own measurements and the packets it holds. Within a
        tick the levels go in turn, each reading what the level above published; the
        tick yields a ``Phase`` after each exchange, so that a host that runs some of
        the drones elsewhere (``formflight.distributed``) can carry the packets
        between them at that point, and resumes when they have been carried. In this
        process the phases need nothing: ``setpoints`` runs straight through.

        Parameters
        ----------
        inbox : Inbox
        owned : ndarray (N,) of bool, optional
            The drones this host computes; default all. The others' rows are neither
            computed nor read, except through packets. With some drones not owned, the
            ``"guard"`` phase must be sent ``(prev, new)``: every drone's setpoint of
            the last tick and its move of this one ``(N, 4)``, as the drones tell each
            other with perfect links.

        Yields
        ------
        Phase
            ``("listen", -1)`` once listening on links that changed, ``("report", k)``
            and ``("level", k)`` after level ``k`` has published (with perfect links
            not after the last level, whose packets no one reads within the tick),
            ``("guard", -1)`` with the moves ready for the separation guard,
            ``("round", -1)`` after each of its rounds when links are not perfect.
        """
        radio = inbox.radio
        mine = _all if owned is None else (lambda rows: rows[owned[rows]])
        if not radio.perfect:
            self.listen_to_neighbours()
        radio.listen(self._links.receiver, self._links.sender, self._links)
        if self.links_version != self._listened:  # new links: listened on before any read
            self._listened = self.links_version
            yield Phase("listen")
        tree = self.tree
        t = self._now = inbox.time
        own_pos = L.pos(inbox.own_state)
        if isinstance(self._leader, Reporting):
            yield from self._report_up(inbox, self._leader, owned)
        # The mission is the leader's: only the leader's host flies it.
        flies_mission = owned is None or bool(owned[self._levels[0]].any())
        leader_row = self._leader.setpoints(inbox) if flies_mission else self._sp
        prev = self._sp
        new = prev.copy()
        step = self.max_speed * self._dt
        # Level by level, each reading what the level above published this tick. Where no
        # follower's link from its parent holds a packet of this tick (every link delays,
        # as lossy links do), no level reads what another publishes now, and every row's
        # arithmetic is its own: the followers go as one batch, with the same numbers and
        # one pass instead of one per level.
        groups: list[tuple[np.ndarray | int, np.ndarray]] = list(enumerate(self._levels))
        if (owned is None and len(groups) > 2
                and not radio.holds_this_tick(self._down[self._followers])):  # fmt: skip
            groups = [groups[0], (self._follower_level, self._followers)]
        # With perfect links no one reads the last level's packets within the tick (the
        # guard takes the moves, not packets): hosts elsewhere go on to it with no exchange.
        last = len(groups) - 1 if radio.perfect else len(groups)
        for i, (k, everyone) in enumerate(groups):
            members = mine(everyone)
            phase = Phase("level", k if isinstance(k, int) else -1)
            if members.size == 0:
                if i < last:
                    yield phase
                continue
            if i == 0:
                target = leader_row[[self._mission], :3]
                new[members, 3] = leader_row[self._mission, 3]
            else:
                heard = radio.receive(self._down[members], acted=True)
                target, yaw = self._follow(members, heard, prev, t)
                new[members, 3] = yaw
            leaving = self.status[members] == OUT
            if np.any(leaving):
                target = target.copy()
                target[leaving] = self._leaving(members[leaving], prev, t)
            # A jump (a new waypoint upstream), not the smooth drift of a ramp.
            moved = np.linalg.norm(target - self._target[members], axis=1) > step + 1e-9
            self._anchor[members[moved]] = own_pos[members[moved]]
            self._target[members] = target
            delta = target - prev[members, :3]
            dist = np.linalg.norm(delta, axis=1, keepdims=True)
            scale = np.minimum(1.0, step / np.maximum(dist, 1e-12))
            new[members, :3] = prev[members, :3] + delta * scale
            level = k if isinstance(k, int) else k[np.isin(everyone, members)]
            radio.publish(
                members, plan=new[members], target=self._target[members],
                anchor=self._anchor[members], transit=self._transit[members],
                status=self.status[members], level=level,
            )  # fmt: skip
            if i < last:
                yield phase
        self._fly_detached(new, prev, t, radio)
        for j, rows in zip(np.flatnonzero(~tree.active), self._obstacle_rows, strict=True):
            if owned is not None:  # what this host's drones hold of it (all alike, perfect)
                rows = rows[owned[self._links.receiver[rows]]]
            new = self._clear_of_obstacle(prev, new, int(j), radio.receive(rows), t)
        told = yield Phase("guard", moves=new)
        if owned is not None:
            prev, new = told
        if radio.perfect:
            self._sp = self._guard(prev, new)
        else:
            self._sp = yield from self._guard_known(prev, new, radio, owned)
        arrived = np.linalg.norm(self._sp[:, :3] - self._target, axis=1) < 1e-9
        self._transit &= ~arrived

    def _follow(
        self, members: np.ndarray, heard: Heard, prev: np.ndarray, t: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each follower's target and yaw from its parent's newest packet.

        Fresh (sent this tick): the parent's broadcast as ideal links give it. Up to
        ``extrapolate_for`` old: moved on at the parent's last velocity. Older, or from
        a parent out of the formation: hold the setpoint. Nothing for ``land_after``:
        leave the formation.
        """
        tree = self.tree
        r = self.rules
        self._heard_at[members] = np.maximum(self._heard_at[members], heard.sent_at)
        age = heard.age
        ppos = heard.state[:, L.POS]
        source = np.where(tree.tight[members, None], ppos, heard.plan[:, :3])
        source = np.where(heard.transit[:, None], heard.target, source)
        stale = age > _EPS
        if np.any(stale):
            drift = world_velocity(heard.state[stale]) * age[stale, None]
            ppos = ppos.copy()
            ppos[stale] += drift
            source[stale] += np.where(heard.transit[stale, None], 0.0, drift)
        target = source + tree.offset[members]
        target = self._hold_until_parent_moved(members, ppos, heard.anchor, heard.target, target)
        yaw = heard.plan[:, 3]
        hold = (age > r.extrapolate_for) | (heard.status == OUT) | ~heard.heard
        if np.any(hold):
            target[hold] = prev[members[hold], :3]
            yaw = np.where(hold, prev[members, 3], yaw)
        lost = (t - self._heard_at[members] > r.land_after) & (self.status[members] != OUT)
        self._leave(members[lost], t)
        return target, yaw

    def _leave(self, drones: np.ndarray, t: float) -> None:
        self.status[drones] = OUT
        self._out_since[drones] = np.minimum(self._out_since[drones], t)

    def _leaving(self, drones: np.ndarray, prev: np.ndarray, t: float) -> np.ndarray:
        """Targets of drones out of the formation: hover ``hold_after``, then go down."""
        out = prev[drones, :3].copy()
        down = t - self._out_since[drones] >= self.rules.hold_after - _EPS
        out[down, 2] -= self.rules.land_speed * self._dt
        return out

    def _fly_detached(self, new: np.ndarray, prev: np.ndarray, t: float, radio: Radio) -> None:
        """Detached drones that still fly on their own: leave when told, or when deaf."""
        gone = np.flatnonzero(~self.tree.active & ~np.isnan(self._silent_at))
        if gone.size == 0:
            return
        told = radio.can_receive(t)[gone]
        deaf_long = t - self._heard_at[gone] > self.rules.land_after
        self._leave(gone[(told | deaf_long) & (self.status[gone] != OUT)], t)
        out = gone[self.status[gone] == OUT]
        new[out, :3] = self._leaving(out, prev, t)
        self._target[out] = new[out, :3]

    def _report_up(
        self, inbox: Inbox, leader: Reporting, owned: np.ndarray | None = None
    ) -> Generator[Phase, Any, None]:
        """Every drone's number, the largest below each, level by level up to the leader.

        Yields ``("report", k)`` after level ``k`` has published its numbers.
        """
        radio = inbox.radio
        own = np.asarray(leader.report(inbox), dtype=np.float64)
        tree = self.tree
        total = own.copy()
        for k in range(len(self._levels) - 1, -1, -1):
            members = self._levels[k]
            if owned is not None:
                members = members[owned[members]]
            if k + 1 < len(self._levels):
                below = self._levels[k + 1]
                if owned is not None:  # the children of this host's drones
                    below = below[owned[tree.parent[below]]]
                heard = radio.receive(self._up_of(below))
                value = np.where(heard.heard, heard.report, -np.inf)
                np.maximum.at(total, tree.parent[below], value)
            radio.publish(members, report=total[members])
            yield Phase("report", k)
        if owned is None or owned[tree.root]:
            leader.reported(float(total[tree.root]))

    def _up_of(self, drones: np.ndarray) -> np.ndarray:
        """Rows of the links from ``drones`` to their parents."""
        return self._up[self._down[drones]]

    def _hold_until_parent_moved(
        self,
        members: np.ndarray,
        parent_pos: np.ndarray,
        parent_anchor: np.ndarray,
        parent_target: np.ndarray,
        target: np.ndarray,
    ) -> np.ndarray:
        """Keep a follower's old target until its parent has travelled the safe distance."""
        travelled = np.linalg.norm(parent_pos - parent_anchor, axis=1)
        parent_settled = np.linalg.norm(parent_target - parent_pos, axis=1) < 1e-3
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

    def _clear_of_obstacle(
        self, prev: np.ndarray, new: np.ndarray, drone: int, heard: Heard, t: float
    ) -> np.ndarray:
        """Rule 4 around detached ``drone``, from the newest packet any drone holds of it.

        A falling drone is where it says it is. A silent one (detached for silence) is
        predicted by the rules it follows (``ContactRules``): within the distance it can
        have drifted, hovering until it has had time to leave, then going down at
        ``land_speed``.
        """
        if not np.any(heard.heard):
            return new
        row = int(np.argmax(heard.sent_at))
        centre = heard.state[row, L.POS]
        r = self.safe_distance
        rules = self.rules
        if np.isnan(self._silent_at[drone]) or t - heard.sent_at[row] <= rules.heartbeat_timeout:
            return self._clear_of_falling(prev, new, centre, r, centre[2] + r)
        radius = r + self.max_speed * (rules.heartbeat_timeout + rules.extrapolate_for)
        down_from = self._silent_at[drone] + rules.land_after + rules.hold_after
        top = centre[2] + radius - rules.land_speed * max(0.0, t - down_from)
        return self._clear_of_falling(prev, new, centre, radius, top)

    def _clear_of_falling(
        self, prev: np.ndarray, new: np.ndarray, obstacle: np.ndarray, r: float, top: float
    ) -> np.ndarray:
        """Rule 4: keep setpoints out of the cylinder of radius ``r`` below ``top`` [m]."""
        ids = np.flatnonzero(self.tree.active)

        def inside(sp: np.ndarray) -> np.ndarray:
            radial = np.linalg.norm(sp[:, :2] - obstacle[:2], axis=1)
            return (radial < r) & (sp[:, 2] < top)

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

    def _guard_known(
        self, prev: np.ndarray, new: np.ndarray, radio: Radio, owned: np.ndarray | None = None
    ) -> Generator[Phase, Any, np.ndarray]:
        """The separation guard of ``_guard`` on what each drone knows of its neighbours.

        Drone ``a`` sees a conflict with neighbour ``b`` when its moved setpoint comes
        closer than the safe distance to what it knows of ``b``'s: ``b``'s setpoint of
        this tick if ``b``'s packet of this tick reached it (zero delay: the drones
        exchange their moves within the tick, as ``_guard`` assumes of everyone), else
        ``b``'s last known setpoint moved on at its last rate, for packets up to
        ``heartbeat_timeout`` old. A drone holds when it sees a conflict with one of
        higher priority; if conflicts remain, every drone that moved and sees one holds.
        With old news two setpoints can come closer than the safe distance; a move
        that takes them apart is then no conflict, so neither is held for good.
        Drones that do not hear each other are not guarded against each other.

        The rounds exchange the moves within the tick: with ``owned``, each round yields
        ``("round", -1)`` with this host's viewers' holds made and ``flag`` whether any
        of them saw a conflict, and is sent back every drone's moves and whether any
        drone saw one (the rounds end for all at once).
        """
        out = new.copy()
        ids = np.flatnonzero(self.tree.active)
        rows = self._nb_rows
        mine = np.ones(rows.size, dtype=bool)
        if owned is not None:
            mine = owned[self._links.receiver[rows]]
            rows = rows[mine]
        heard = radio.receive(rows)
        viewer = self._links.receiver[rows]
        other = self._links.sender[rows]
        fresh = np.zeros(mine.size, dtype=bool)  # per neighbour link, known to its viewer
        fresh[mine] = heard.heard & (heard.age <= _EPS)
        fresh_mine = fresh[mine]
        stale = heard.heard & ~fresh_mine & (heard.age <= self.rules.heartbeat_timeout)
        rate = (heard.plan[:, :3] - heard.flown[:, :3]) / self._dt
        speed = np.linalg.norm(rate, axis=1, keepdims=True)
        rate *= np.minimum(1.0, self.max_speed / np.maximum(speed, 1e-12))
        guess = heard.plan[:, :3] + rate * np.where(stale, heard.age, 0.0)[:, None]
        s_view, s_other, s_guess = viewer[stale], other[stale], guess[stale]
        # Where each viewer stood from its guess: the same in every round of the guard.
        d_before = np.linalg.norm(prev[s_view, :3] - s_guess, axis=1)
        n = self.tree.n_drones

        def seen() -> tuple[np.ndarray, np.ndarray]:
            pairs = ids[conflicts(out[ids, :3], self.safe_distance)]
            a = np.concatenate([pairs[:, 0], pairs[:, 1]])
            b = np.concatenate([pairs[:, 1], pairs[:, 0]])
            if owned is not None:  # this host's viewers only
                b, a = b[owned[a]], a[owned[a]]
            linked = np.zeros(a.size, dtype=bool)
            if self._nb_keys.size and a.size:
                key = a * n + b
                pos = np.minimum(np.searchsorted(self._nb_keys, key), self._nb_keys.size - 1)
                linked = (self._nb_keys[pos] == key) & fresh[self._nb_order[pos]]
            # Closer than safe, and closer than before: moving apart is always allowed.
            before = np.linalg.norm(prev[a, :3] - prev[b, :3], axis=1)
            closer = np.linalg.norm(out[a, :3] - out[b, :3], axis=1) < before
            ok = linked & closer
            d_new = np.linalg.norm(out[s_view, :3] - s_guess, axis=1)
            close = (d_new < self.safe_distance) & (d_new < d_before)
            return (np.concatenate([a[ok], s_view[close]]),
                    np.concatenate([b[ok], s_other[close]]))  # fmt: skip

        for _ in range(3):
            v, o = seen()
            lower = v[self._priority[v] > self._priority[o]]
            out[lower, :3] = prev[lower, :3]
            if owned is not None:
                out, anyone = yield Phase("round", moves=out, flag=v.size > 0)
            else:
                anyone = v.size > 0
            if not anyone:
                return out
        while True:
            v, _ = seen()
            moved = v[np.any(out[v, :3] != prev[v, :3], axis=1)]
            out[moved, :3] = prev[moved, :3]
            if owned is not None:
                out, anyone = yield Phase("round", moves=out, flag=moved.size > 0)
            else:
                anyone = moved.size > 0
            if not anyone:
                return out
