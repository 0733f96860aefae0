"""The agents: each drone's high-level logic with its messages in and its setpoint out.

An ``AgentGroup`` is the drones one host computes (one drone on a vehicle's
companion computer, or several in one process). It holds the scenario's own
planner (``planning.default.default_planner``, the same code the simulator
runs in one process) and runs its tick on its own drones' rows only
(``HierarchyPlanner.tick(inbox, owned)``): its drones' measurements and the
packets their links hold come in, their publications and setpoints go out,
and nothing else is read. No transport here: ``handle`` takes a message and
returns the answer, so the same agent is hosted over zenoh
(``distributed.host``) or called directly in a test.

The phases of a tick: ``wire.PHASE`` in, ``wire.DONE`` out. The first phase
message of a tick carries the drones' state estimates ``(K, 12)``, the
packets their links hold (``PACKET_COLUMNS``) and the drones whose agents
were lost since the last tick ``(M, 1)``; each later one carries what the
hosts' last answers asked for:

- ``PACKETS``: the packets as they stand now;
- ``VIEWS``: every host's ``view_rows``;
- ``GUARD``: every drone's last setpoint and move ``(N, 4)`` each;
- ``ROUND``: every drone's moves after a guard round, and whether any drone
  saw a conflict.

Every answer's arrays, in order:
1. publications (``PUBLISHED_COLUMNS``);
2. the (receiver, age) of the packets acted on;
3. ``control``: what is needed next, the links' version, this host's flag;
4. the links, when they changed;
5. the phase's own rows: views, moves, or at the end the setpoints ``(K, 4)``.

An answer is kept, so a phase message that comes twice (re-sent after a
timeout) gets the same answer again and changes nothing.

Called by level (``calls_by_level``: a formation over perfect links, whose tree
and phases never change): phase ``k`` of a tick goes only to the hosts with a
drone at level ``k`` of the tree, then the guard phase to every host. A host's
first message of a tick starts it, with the arrays of a first phase, whatever
its number; the host steps through the levels that hold none of its drones with
no exchange (they read and publish nothing), and past its last level on to the
guard, whose moves it sends at once. Each level then costs a message to the
hosts that act at it only, with the same phases, packets and arithmetic.
"""

from __future__ import annotations

from collections.abc import Generator, Sequence
from typing import Any

import numpy as np

from formflight.distributed.wire import DONE, EVENTS, PHASE, Message
from formflight.dynamics import layout as L
from formflight.errors import FormflightError
from formflight.planning.base import NO_MESSAGES, Inbox
from formflight.planning.hierarchy import HierarchyPlanner, Phase
from formflight.planning.radio import IN_FORMATION, OUT, Heard
from formflight.planning.recovery import RecoveringPlanner, View, merged_view
from formflight.result import Event

# A packet a link holds, as one row: link row, sender, sent_at, then the fields.
PACKET_FIELDS: tuple[tuple[str, int], ...] = (
    ("state", L.N_STATE),
    ("flown", L.N_SETPOINT),
    ("plan", L.N_SETPOINT),
    ("target", 3),
    ("anchor", 3),
    ("transit", 0),
    ("status", 0),
    ("level", 0),
    ("report", 0),
)
PACKET_COLUMNS = 3 + sum(max(w, 1) for _, w in PACKET_FIELDS)
# The row of a link that has held nothing (``planning.radio.Heard``): sent at -inf, NaN
# in every float field, not in transit, status OUT, level -1.
_NOTHING_HEARD = np.concatenate(
    [[np.nan, np.nan, -np.inf]]
    + [np.full(max(w, 1), {"transit": 0.0, "status": float(OUT), "level": -1.0}.get(n, np.nan))
       for n, w in PACKET_FIELDS]
)  # fmt: skip
# A publication as one row: drone, then the fields the hierarchy publishes (a field a
# publication leaves out is NaN here, and not put into the packet).
PUBLISHED_FIELDS: tuple[tuple[str, int], ...] = (
    ("plan", L.N_SETPOINT),
    ("target", 3),
    ("anchor", 3),
    ("transit", 0),
    ("status", 0),
    ("level", 0),
    ("report", 0),
)
# Drone, which fields it published (bit i for PUBLISHED_FIELDS[i]), then the fields.
PUBLISHED_COLUMNS = 2 + sum(max(w, 1) for _, w in PUBLISHED_FIELDS)
_DTYPES = {"transit": np.bool_, "status": np.int64, "level": np.int64}
_EMPTY: dict[str, Any] = {"transit": False, "status": IN_FORMATION, "level": -1}


class Unsupported(FormflightError):
    """A scenario whose planner the distributed hosts do not run."""


def supported_planner(planner: Any) -> Any:
    """The planner as a host runs it: a formation (``HierarchyPlanner``, with its waypoint
    mission or landing guidance), or one that recovers from failures around it."""
    tree = planner.hierarchy if isinstance(planner, RecoveringPlanner) else planner
    if not isinstance(tree, HierarchyPlanner):
        raise Unsupported(
            f"run-distributed: a {type(planner).__name__} is not run on agents: the agents "
            "fly a [formation] (a scenario without one flies waypoint lists, no exchange)"
        )
    return planner


def calls_by_level(planner: Any, perfect: bool) -> bool:
    """Whether a lockstep tick calls each host only at its drones' levels (the module's
    docstring): a formation (no recovery around it, whose tree would change) over
    perfect links, whose leader gathers no report up the tree."""
    return perfect and isinstance(planner, HierarchyPlanner) and not planner.leader_reports


def columns(values: dict[str, np.ndarray], fields: Sequence[tuple[str, int]]) -> np.ndarray:
    """The named fields side by side as float64 columns."""
    return np.column_stack([np.asarray(values[n], dtype=float).reshape(-1, max(w, 1))
                            for n, w in fields])  # fmt: skip


def split(table: np.ndarray, fields: Sequence[tuple[str, int]]) -> dict[str, np.ndarray]:
    """``columns`` undone: each field with its width and dtype."""
    out: dict[str, np.ndarray] = {}
    at = 0
    for name, width in fields:
        block = table[:, at : at + max(width, 1)]
        at += max(width, 1)
        value = block if width else block[:, 0]
        out[name] = value.astype(_DTYPES.get(name, np.float64))
    return out


class ProxyRadio:
    """A host's side of the message layer: the packets its drones' links hold, as sent.

    ``receive`` serves the rows of links into this host's drones from the last
    packets the coordinator carried; ``publish`` keeps what the drones publish,
    for the coordinator to put into their packets.
    """

    def __init__(self, n_drones: int, perfect: bool = True,
                 receive_fails: np.ndarray | None = None) -> None:  # fmt: skip
        self.n = n_drones
        self.perfect = perfect
        # When each drone's own radio stops receiving [s]: its own hardware, known to it.
        self._receive_fails = (np.full(n_drones, np.inf) if receive_fails is None
                               else np.asarray(receive_fails, dtype=float))  # fmt: skip
        self.time = -np.inf
        self._rows = np.zeros(0, dtype=np.int64)
        self._sender = np.zeros(0, dtype=np.int64)
        self._sent = np.zeros(0)
        self._fields: dict[str, np.ndarray] = {}
        self._published: list[np.ndarray] = []
        self._ages: list[np.ndarray] = []
        # Real time: the newest packet of each (receiver, sender) pair carried.
        self._pairs: tuple[np.ndarray, np.ndarray] | None = None
        self._listening = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))

    def load(self, time: float, packets: np.ndarray) -> None:
        """The packets held on this host's links, one row each (``PACKET_COLUMNS``)."""
        self.time = time
        order = np.argsort(packets[:, 0], kind="stable")
        table = packets[order]
        self._rows = table[:, 0].astype(np.int64)
        self._sender = table[:, 1].astype(np.int64)
        self._sent = table[:, 2].copy()
        self._fields = split(table[:, 3:], PACKET_FIELDS)

    def load_pairs(self, time: float, packets: np.ndarray, receivers: np.ndarray) -> None:
        """Real time: the packets carried now, kept by link (receiver, sender).

        The newest packet of each pair stays until the pair is carried again, so a
        link this host's planner starts listening to within a tick (after a reform)
        reads what it last held, or nothing, as the coordinator's radio keeps it.
        """
        self.time = time
        key = receivers[:, 0].astype(np.int64) * self.n + packets[:, 1].astype(np.int64)
        if self._pairs is None:
            self._pairs = (np.zeros(0, dtype=np.int64), np.zeros((0, PACKET_COLUMNS)))
        old_keys, old_rows = self._pairs
        keep = ~np.isin(old_keys, key)
        keys = np.concatenate([old_keys[keep], key])
        rows = np.concatenate([old_rows[keep], packets])
        order = np.argsort(keys, kind="stable")
        self._pairs = (keys[order], rows[order])

    def listen(self, receiver: np.ndarray, sender: np.ndarray, token: object) -> None:
        """The links read from now on (by pair, in real time); in lockstep nothing:
        the coordinator listens on the same links for the whole swarm."""
        self._listening = (np.asarray(receiver, dtype=np.int64), np.asarray(sender, dtype=np.int64))

    def receive(self, rows: np.ndarray, acted: bool = False) -> Heard:
        """The packets on link rows ``rows`` (each into one of this host's drones)."""
        rows = np.asarray(rows, dtype=np.int64)
        if self._pairs is not None:
            return self._receive_pairs(rows, acted)
        pos = np.searchsorted(self._rows, rows)
        pos = np.minimum(pos, max(self._rows.size - 1, 0))
        have = (self._rows.size > 0) & (self._rows[pos] == rows) if rows.size else np.zeros(0, bool)
        if rows.size and not np.all(have):
            missing = rows[~have]
            raise FormflightError(f"agent: link rows {missing.tolist()} were not carried here")
        sent = self._sent[pos] if rows.size else np.zeros(0)
        heard = Heard(self._sender[pos] if rows.size else np.zeros(0, np.int64), sent,
                      self.time, lambda name: self._fields[name][pos].copy(),
                      frozenset(self._fields))  # fmt: skip
        if acted:
            self._acted(rows, heard)
        return heard

    def _receive_pairs(self, rows: np.ndarray, acted: bool) -> Heard:
        """``receive`` from the packets kept by pair (``load_pairs``): a pair never
        carried has held nothing (``Heard``'s empty link)."""
        assert self._pairs is not None
        receiver, sender = self._listening
        key = receiver[rows] * self.n + sender[rows]
        keys, table = self._pairs
        pos = np.minimum(np.searchsorted(keys, key), max(keys.size - 1, 0))
        have = (keys[pos] == key) if keys.size else np.zeros(key.size, dtype=bool)
        got = np.tile(_NOTHING_HEARD, (key.size, 1))
        got[have] = table[pos[have]]
        fields = split(got[:, 3:], PACKET_FIELDS)
        heard = Heard(sender[rows], got[:, 2], self.time, lambda name: fields[name].copy(),
                      frozenset(fields))  # fmt: skip
        if acted:
            self._acted(rows, heard)
        return heard

    def _acted(self, rows: np.ndarray, heard: Heard) -> None:
        """Keep the (receiver, age) of the packets acted on, in the order read."""
        receiver = self._listening[0][rows] if rows.size else np.zeros(0, dtype=np.int64)
        self._ages.append(np.column_stack([receiver.astype(float), heard.age]))

    def publish(self, drones: np.ndarray, **fields: Any) -> None:
        """Keep what ``drones`` publish (the hierarchy's per-level fields)."""
        drones = np.asarray(drones, dtype=np.int64)
        values = {name: np.broadcast_to(np.asarray(fields.get(name, _EMPTY.get(name, np.nan))),
                                        (drones.size, max(w, 1)) if w else (drones.size,))
                  for name, w in PUBLISHED_FIELDS}  # fmt: skip
        missing = set(fields) - {n for n, _ in PUBLISHED_FIELDS}
        if missing:
            raise FormflightError(f"agent: publish: fields {sorted(missing)} are not carried")
        mask = sum(1 << i for i, (n, _) in enumerate(PUBLISHED_FIELDS) if n in fields)
        self._published.append(np.column_stack([drones.astype(float),
                                                np.full(drones.size, float(mask)),
                                                columns(values, PUBLISHED_FIELDS)]))  # fmt: skip

    def holds_this_tick(self, rows: np.ndarray) -> bool:
        """Whether a link holds a packet of this tick (hosts always go level by level)."""
        return True

    def can_receive(self, time: float) -> np.ndarray:
        """``(N,)`` bool: whose radio still receives at ``time`` (``Radio.can_receive``)."""
        return time < self._receive_fails - 1e-9

    def take(self) -> tuple[np.ndarray, np.ndarray]:
        """This phase's publications, and the (receiver, age) of the packets acted on."""
        pub = (np.concatenate(self._published) if self._published
               else np.zeros((0, PUBLISHED_COLUMNS)))  # fmt: skip
        ages = np.concatenate(self._ages) if self._ages else np.zeros((0, 2))
        self._published, self._ages = [], []
        return pub, ages


# What a host needs next, said in every answer (``control`` array).
PACKETS, VIEWS, GUARD, FINAL, ROUND = 0, 1, 2, 3, 4
# The most phases a tick may take in one host (the guard's rounds end well before).
MAX_LOCAL_PHASES = 4096
# A watched drone's newest packet as one row: sender, sent_at, state, flown, status.
VIEW_COLUMNS = 2 + L.N_STATE + L.N_SETPOINT + 1


def view_rows(view: View) -> np.ndarray:
    """The drones a ``View`` has seen, one row each (``VIEW_COLUMNS``)."""
    who = np.flatnonzero(view.seen)
    return np.column_stack([who.astype(float), view.sent_at[who], view.state[who],
                            view.flown[who], view.status[who].astype(float)])  # fmt: skip


def view_of_rows(table: np.ndarray, n_drones: int) -> View:
    """The newest row per drone of every host's ``view_rows``, as one ``View``."""
    views = []
    for row in table:
        v = View(np.zeros(n_drones, dtype=bool), np.full(n_drones, -np.inf),
                 np.full((n_drones, L.N_STATE), np.nan),
                 np.full((n_drones, L.N_SETPOINT), np.nan),
                 np.full(n_drones, OUT, dtype=np.int64))  # fmt: skip
        d = int(row[0])
        v.seen[d] = True
        v.sent_at[d] = row[1]
        v.state[d] = row[2 : 2 + L.N_STATE]
        v.flown[d] = row[2 + L.N_STATE : 2 + L.N_STATE + L.N_SETPOINT]
        v.status[d] = int(row[-1])
        views.append(v)
    return merged_view(views, n_drones)


def events_bytes(events: Sequence[Event]) -> np.ndarray:
    """Events as the UTF-8 bytes of their lines, one byte per value (``bytes_events``)."""
    text = "\x1e".join(f"{e.time!r}\x1f{e.kind}\x1f{e.drone}\x1f{e.detail}" for e in events)
    return np.frombuffer(text.encode(), dtype=np.uint8).astype(float).reshape(-1, 1)


def bytes_events(values: np.ndarray) -> list[Event]:
    """``events_bytes`` undone."""
    text = bytes(values.astype(np.uint8).ravel()).decode()
    out = []
    for line in text.split("\x1e") if text else []:
        t, kind, drone, detail = line.split("\x1f", 3)
        out.append(Event(float(t), kind, int(drone), detail))
    return out


class AgentGroup:
    """The drones ``drones`` of a scenario, as one host computes them.

    Parameters
    ----------
    planner : HierarchyPlanner or RecoveringPlanner
        The scenario's planner, built in this host (``supported_planner``).
    drones : sequence of int
        The drones this host computes.
    """

    def __init__(self, planner: Any, drones: Sequence[int], links: Any = None) -> None:
        self.planner = planner
        self.hierarchy: HierarchyPlanner = getattr(planner, "hierarchy", planner)
        n = self.hierarchy.tree.n_drones
        self.drones = np.asarray(sorted(drones), dtype=np.int64)
        self.owned = np.zeros(n, dtype=bool)
        self.owned[self.drones] = True
        perfect = True if links is None else links.perfect
        fails = None if links is None else links.receive_fails
        self.radio = ProxyRadio(n, perfect, fails)
        self._n = n
        self._tick: Generator[Phase, Any, None] | None = None
        self._phase: Phase | None = None
        self._expect = PACKETS
        self._told_links = -1
        self._last: tuple[int, int] | None = None
        self._answer: Message | None = None
        self.host = 0
        self.by_level = calls_by_level(planner, perfect)
        self._tick_number = -1  # the tick begun last (called by level)
        self._at = 0  # the level the tick's next step flies (called by level)

    @property
    def events(self) -> list[Event]:
        """The planner's decisions so far (every host makes the same)."""
        return list(self.planner.events)

    def handle(self, msg: Message) -> Message | None:
        """The answer to phase message ``msg``; None for one older than the last answered."""
        if msg.kind == EVENTS:
            return Message(DONE, self.host, msg.tick, msg.phase, msg.time,
                           (events_bytes(self.events),))  # fmt: skip
        if msg.kind != PHASE:
            raise FormflightError(f"agent: a phase message expected, got kind {msg.kind}")
        key = (msg.tick, msg.phase)
        if self._last is not None:
            if key == self._last:
                return self._answer  # a repeat: the same answer, nothing recomputed
            if key < self._last:
                return None
        answer = self._step_by_level(msg) if self.by_level else self._step(msg)
        self._last, self._answer = key, answer
        return answer

    def _begin(self, time: float, states: np.ndarray, packets: np.ndarray, lost: np.ndarray,
               receivers: np.ndarray | None = None) -> None:  # fmt: skip
        """Start a tick: the lost drones noticed, the measurements and packets loaded
        (by link row, or in real time by pair with the links' ``receivers``)."""
        if lost.size and isinstance(self.planner, RecoveringPlanner):
            self.planner.notice_lost(lost[:, 0].astype(np.int64).tolist(),
                                     "its agent is gone (liveliness token lost)")  # fmt: skip
        own = np.full((self._n, L.N_STATE), np.nan)
        own[self.drones] = states
        if receivers is None:
            self.radio.load(time, packets)
        else:
            self.radio.load_pairs(time, packets, receivers)
        inbox = Inbox(time, own, NO_MESSAGES, self.radio)  # type: ignore[arg-type]
        self._tick = self.planner.tick(inbox, self.owned)

    def tick_alone(self, time: float, states: np.ndarray, packets: np.ndarray, lost: np.ndarray,
                   receivers: np.ndarray, views: np.ndarray) -> tuple[np.ndarray, ...]:  # fmt: skip
        """A whole tick on what this host holds, with no exchange inside it (real time).

        Each phase is answered here: the packets stay as loaded (in real time no
        packet is of this tick: a drone's plan reaches the others a planner period
        later, ``distributed.realtime``), the watch phase gets ``views`` (the newest
        packet of each watched drone, ``VIEW_COLUMNS``, as the coordinator's air
        holds them), the guard its own setpoints and moves, each guard round its own
        moves and flag. For the drones owned, these are exactly the answers of the
        in-process tick on the same packets (no neighbour's packet is fresh, so
        only the viewer's own rows enter the guard). ``packets`` come with their
        links' ``receivers`` ``(M, 1)`` and are kept by pair (``ProxyRadio.load_pairs``).

        Returns the arrays of a final answer (the module's docstring), the setpoints
        last; the (receiver, age) of the packets acted on come with the number of the
        phase that read them.
        """
        self._begin(time, states, packets, lost, receivers)
        assert self._tick is not None
        pubs, ages = [], []
        sent: Any = None
        for count in range(MAX_LOCAL_PHASES):
            try:
                self._phase = self._tick.send(sent) if count else next(self._tick)
            except StopIteration:
                self._phase = None
            pub, age = self.radio.take()
            pubs.append(pub)
            ages.append(np.column_stack([age, np.full(age.shape[0], float(count))]))
            phase = self._phase
            if phase is None:
                break
            if phase.name == "watch":
                sent = [view_of_rows(views, self._n)]
            elif phase.name == "guard":
                sent = (self.hierarchy.current.copy(), np.asarray(phase.moves))
            elif phase.name == "round":
                sent = (np.asarray(phase.moves).copy(), bool(phase.flag))
            else:
                sent = None
        else:
            raise FormflightError(f"agent: a tick took more than {MAX_LOCAL_PHASES} phases")
        h = self.hierarchy
        control = np.array([[FINAL, h.links_version, 0.0]])
        return (np.concatenate(pubs), np.concatenate(ages), control, self._changed_links(),
                self.planner.current[self.drones].copy())  # fmt: skip

    def _changed_links(self) -> np.ndarray:
        """The links (receiver, sender, watched) if they changed since last told, else none."""
        h = self.hierarchy
        if h.links_version == self._told_links:
            return np.zeros((0, 3))
        self._told_links = h.links_version
        watched = np.zeros(h.links.receiver.size)
        watched[getattr(h, "watch_rows", np.zeros(0, dtype=np.int64))] = 1.0
        return np.column_stack([h.links.receiver, h.links.sender, watched]).astype(float)

    def _step_by_level(self, msg: Message) -> Message:
        """Phase ``msg.phase`` called by level: level ``msg.phase`` (the arrays of a
        first phase if the tick starts here, else its packets), or after the last
        level the guard ``(prev, moves)``; each level without this host's drones is
        stepped through here, before it and after."""
        last = len(self.hierarchy.levels) - 1
        if msg.phase > last:
            at_guard = self._phase is not None and self._phase.name == "guard"
            if msg.tick != self._tick_number or not at_guard:
                raise FormflightError("agent: the guard was called before this host's levels")
            self._advance(tuple(msg.arrays))
        else:
            if msg.tick != self._tick_number:
                self._tick_number = msg.tick
                self._begin(msg.time, *msg.arrays)
                self._at = 0
            else:
                self.radio.load(msg.time, msg.arrays[0])
            while self._at <= last and (self._at <= msg.phase or not self._owns(self._at)):
                if self._at < msg.phase and self._owns(self._at):
                    raise FormflightError(f"agent: level {self._at} of this host was not called")
                self._advance(None)
                self._at += 1
        pub, ages = self.radio.take()
        if self._phase is None:
            self._expect, extra = FINAL, self.planner.current[self.drones].copy()
        elif self._phase.name == "guard":
            self._expect, extra = GUARD, np.asarray(self._phase.moves)[self.drones]
        elif self._phase.name == "level":
            self._expect, extra = PACKETS, np.zeros((0, 1))
        else:
            raise FormflightError(f"agent: a {self._phase.name!r} phase called by level")
        control = np.array([[self._expect, self.hierarchy.links_version, 0.0]])
        return Message(DONE, self.host, msg.tick, msg.phase, msg.time,
                       (pub, ages, control, self._changed_links(), extra))  # fmt: skip

    def _owns(self, level: int) -> bool:
        return bool(self.owned[self.hierarchy.levels[level]].any())

    def _advance(self, sent: Any) -> None:
        """The tick's next step, sent ``sent`` (None to a tick not started: it starts)."""
        assert self._tick is not None
        try:
            self._phase = self._tick.send(sent)
        except StopIteration:
            self._phase = None

    def _step(self, msg: Message) -> Message:
        sent: Any = None
        if msg.phase == 0:
            self._begin(msg.time, *msg.arrays)
        elif self._expect == PACKETS:
            self.radio.load(msg.time, msg.arrays[0])
        elif self._expect == VIEWS:
            sent = [view_of_rows(msg.arrays[0], self._n)]
        elif self._expect == GUARD:
            sent = tuple(msg.arrays)
        elif self._expect == ROUND:
            moves, anyone = msg.arrays
            sent = (moves.copy(), bool(anyone[0, 0]))
        assert self._tick is not None
        try:
            self._phase = self._tick.send(sent) if msg.phase else next(self._tick)
        except StopIteration:
            self._phase = None
        pub, ages = self.radio.take()
        if self._phase is None:
            self._expect, extra = FINAL, self.planner.current[self.drones].copy()
        elif self._phase.name == "watch":
            self._expect, extra = VIEWS, view_rows(self._phase.view)
        elif self._phase.name == "guard":
            self._expect, extra = GUARD, np.asarray(self._phase.moves)[self.drones]
        elif self._phase.name == "round":
            self._expect, extra = ROUND, np.asarray(self._phase.moves)[self.drones]
        else:
            self._expect, extra = PACKETS, np.zeros((0, 1))
        h = self.hierarchy
        links = self._changed_links()
        flag = float(self._phase.flag) if self._phase is not None else 0.0
        control = np.array([[self._expect, h.links_version, flag]], dtype=float)
        return Message(DONE, self.host, msg.tick, msg.phase, msg.time,
                       (pub, ages, control, links, extra))  # fmt: skip
