"""The coordinator's side of a lockstep tick: the planner the simulator's loop flies.

``LockstepPlanner`` is a ``planning.base.Planner``: ``simulation.run`` flies it
like any planner, so the physics (the compiled kernel), the clock, the link
model (``planning.radio.Radio``, with its seeded draws) and the result stay
the coordinator's, unchanged. What it does at each tick is carry the tick to
the agent hosts in its phases (``distributed.agent``): the drones' state
estimates and the packets their links hold go out, their publications come
back and go into the packets, level by level; then every drone's move goes
to every drone for the separation guard (perfect links: every drone hears
every drone at once), and the setpoints come back. Physics advances only
when every host has answered the last phase.

The transport is given: ``DirectTransport`` calls the agents in this process
(for tests of the protocol), ``distributed.zenoh_transport.ZenohTransport``
carries the same messages between processes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from formflight.distributed.agent import (
    FINAL,
    GUARD,
    PACKET_FIELDS,
    PACKETS,
    PUBLISHED_FIELDS,
    ROUND,
    VIEWS,
    AgentGroup,
    bytes_events,
    calls_by_level,
    columns,
    split,
    supported_planner,
)
from formflight.distributed.wire import EVENTS, PHASE, Message
from formflight.dynamics import layout as L
from formflight.errors import FormflightError
from formflight.io.scenario import Scenario
from formflight.planning.base import Inbox, Links
from formflight.planning.default import default_planner
from formflight.planning.radio import OUT, ContactRules, Radio
from formflight.result import Event
from formflight.simulation.messages import link_settings
from formflight.simulation.run import probe_simulator

Arrays = tuple[np.ndarray, ...]


class Transport(Protocol):
    """Carries one phase to every host and brings back every answer, in host order.

    A host given None, or lost on the way, answers None. ``lost`` is the hosts lost
    so far; ``events`` the planner's events as a host that is not lost keeps them.
    """

    def exchange(
        self, tick: int, phase: int, time: float, arrays: Sequence[Arrays | None]
    ) -> list[Message | None]: ...

    def events(self) -> list[Event]: ...

    def lost(self) -> set[int]: ...


# The event of a drone whose agent host the network lost.
HOST_LOST = "host_lost"
# The most phases one tick may take (a tree of that many levels is refused by then).
MAX_PHASES = 256


def host_planner(scenario: Scenario) -> Any:
    """The scenario's planner as every host and the coordinator build it (or ``Unsupported``).

    The landing guidance identifies the loop by probe flights of one drone
    (``simulation.run.probe_simulator``), flown by each host that builds it.
    """
    return supported_planner(default_planner(scenario, probe_simulator(scenario)))


def split_drones(n_drones: int, per_host: int) -> list[list[int]]:
    """Drones ``0 .. n-1`` in consecutive groups of ``per_host`` (the last may be smaller)."""
    return [list(range(k, min(k + per_host, n_drones))) for k in range(0, n_drones, per_host)]


class DirectTransport:
    """The agents called in this process: the protocol without a network.

    ``lose`` maps a host to the tick from which it is lost (a test's killed process).
    """

    def __init__(self, scenario: Scenario, hosts: Sequence[Sequence[int]],
                 lose: dict[int, int] | None = None) -> None:  # fmt: skip
        links = link_settings(scenario)
        self.groups = [AgentGroup(host_planner(scenario), drones, links) for drones in hosts]
        for h, g in enumerate(self.groups):
            g.host = h
        self._lose = lose or {}
        self._gone: set[int] = set()

    def exchange(
        self, tick: int, phase: int, time: float, arrays: Sequence[Arrays | None]
    ) -> list[Message | None]:
        """Each host's answer to its phase message."""
        self._gone |= {h for h, at in self._lose.items() if tick >= at}
        out: list[Message | None] = []
        for h, (group, mine) in enumerate(zip(self.groups, arrays, strict=True)):
            if mine is None or h in self._gone:
                out.append(None)
                continue
            answer = group.handle(Message(PHASE, h, tick, phase, time, mine))
            assert answer is not None  # a new phase always gets an answer
            out.append(answer)
        return out

    def lost(self) -> set[int]:
        """The hosts lost so far."""
        return set(self._gone)

    def events(self) -> list[Event]:
        """The record of the first host not lost."""
        first = next(g for h, g in enumerate(self.groups) if h not in self._gone)
        answer = first.handle(Message(EVENTS, 0, 0, 0, 0.0))
        assert answer is not None
        return bytes_events(answer.arrays[0])


class LockstepPlanner:
    """The scenario's formation, its drones' logic computed by agent hosts, in lockstep.

    Parameters
    ----------
    scenario : Scenario
    hosts : sequence of sequence of int
        The drones of each host.
    transport : Transport
    """

    def __init__(self, scenario: Scenario, hosts: Sequence[Sequence[int]],
                 transport: Transport) -> None:  # fmt: skip
        # The links of the tree flown at the start; the hosts say when they change.
        planner = host_planner(scenario)
        self._links = planner.links
        self._links_version = 0
        self._hosts = [np.asarray(sorted(h), dtype=np.int64) for h in hosts]
        self._transport = transport
        self._last = np.array([[*d.initial_position, d.initial_yaw] for d in scenario.drones])
        self._tick = 0
        self._rows = host_rows(self._links, self._hosts)
        self.phase_messages = 0
        self._gone = LostHosts(scenario, self._hosts)
        self._lost = self._gone.hosts
        # Called by level: the hosts with drones at each level (the tree never changes).
        self._level_hosts: list[list[int]] | None = None
        if calls_by_level(planner, link_settings(scenario).perfect):
            self._level_hosts = [[k for k, h in enumerate(self._hosts) if np.isin(h, level).any()]
                                 for level in planner.levels]  # fmt: skip

    @property
    def links(self) -> Links:
        """The formation's links, as the hosts' planners listen to them."""
        return self._links

    @property
    def events(self) -> Sequence[Event]:
        """The planner's decisions so far, as the hosts made them (asked each time), and
        the hosts lost (``host_lost``)."""
        return sorted([*self._transport.events(), *self._gone.events],
                      key=lambda e: (e.time, e.drone))  # fmt: skip

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        """One tick, carried to the hosts phase by phase; ``(N, 4)`` setpoints.

        A host lost (``Transport.lost``) gets nothing more. Its drones fly their
        vehicles' own failsafe (``failsafe``), their packets say they have left the
        formation, and the other hosts are told at the next tick, so that a planner
        that recovers from failures bypasses them.
        """
        radio = inbox.radio
        t = inbox.time
        radio.listen(self._links.receiver, self._links.sender, self._links)
        self._gone.mark(self._transport.lost(), t)
        notice = self._gone.notice()
        lost_packets(radio, self._gone.drones(), self._last)
        out = self._last.copy()
        if self._level_hosts is not None:
            out = self._by_level(inbox, notice, out)
        else:
            out = self._by_phase(inbox, notice, out)
        gone = self._gone.drones()
        out[gone] = self._gone.failsafe(self._last, gone, t)
        self._tick += 1
        self._last = out.copy()
        return out

    def _by_phase(self, inbox: Inbox, notice: np.ndarray, out: np.ndarray) -> np.ndarray:
        """The tick's phases as the hosts' answers ask for them, every host in each."""
        radio = inbox.radio
        t = inbox.time
        packets = packets_by_host(radio, self._rows)
        arrays: list[Arrays | None] = [
            (inbox.own_state[h], p, notice) for h, p in zip(self._hosts, packets, strict=True)
        ]
        for phase in range(MAX_PHASES):
            got = self._exchange(radio, phase, t, arrays)
            answers = [a for a in got if a is not None]
            alive = [h for k, h in enumerate(self._hosts) if got[k] is not None]
            need = {_need(a) for a in answers}
            if len(need) != 1:
                raise FormflightError(f"agents: the hosts disagree on the next phase ({need})")
            (kind,) = need
            extras = [a.arrays[4] for a in answers]
            if kind == FINAL:
                for h, rows in zip(alive, extras, strict=True):
                    out[h] = rows
                break
            if kind == VIEWS:
                table = np.concatenate(extras)
                arrays = [(table,)] * len(self._hosts)
            elif kind in (GUARD, ROUND):
                moves = self._last.copy()  # a lost drone's vehicle holds its setpoint
                for h, rows in zip(alive, extras, strict=True):
                    moves[h] = rows
                if kind == GUARD:
                    arrays = [(self._last, moves)] * len(self._hosts)
                else:
                    anyone = any(a.arrays[2][0, 2] > 0 for a in answers)
                    arrays = [(moves, np.array([[float(anyone)]]))] * len(self._hosts)
            else:
                arrays = [(p,) for p in packets_by_host(radio, self._rows)]
        else:
            raise FormflightError(f"agents: a tick took more than {MAX_PHASES} phases")
        return out

    def _by_level(self, inbox: Inbox, notice: np.ndarray, out: np.ndarray) -> np.ndarray:
        """The tick called by level (``agent.calls_by_level``): level k's phase to the
        hosts with drones at level k (the first call of a tick with the arrays of a
        first phase), then the guard to every host."""
        assert self._level_hosts is not None
        radio = inbox.radio
        t = inbox.time
        n_hosts = len(self._hosts)
        begun = np.zeros(n_hosts, dtype=bool)
        moves_of: dict[int, np.ndarray] = {}
        for level, called in enumerate(self._level_hosts):
            calls = [k for k in called if k not in self._lost]
            arrays: list[Arrays | None] = [None] * n_hosts
            packets = packets_by_host(radio, [self._rows[k] for k in calls])  # theirs only
            for k, held in zip(calls, packets, strict=True):
                own = inbox.own_state[self._hosts[k]]
                arrays[k] = (held,) if begun[k] else (own, held, notice)
                begun[k] = True
            for k, answer in enumerate(self._exchange(radio, level, t, arrays)):
                if answer is not None and _need(answer) == GUARD:
                    moves_of[k] = answer.arrays[4]
                elif answer is not None and _need(answer) != PACKETS:
                    raise FormflightError(f"agents: host {k} asks for {_need(answer)} at a level")
        alive = [k for k in range(n_hosts) if k not in self._lost]
        missing = [k for k in alive if k not in moves_of]
        if missing:
            raise FormflightError(f"agents: hosts {missing} did not reach the guard")
        moves = self._last.copy()  # a lost drone's vehicle holds its setpoint
        for k in alive:
            moves[self._hosts[k]] = moves_of[k]
        both = (self._last, moves)  # one object: a transport may send it once to all
        guard: list[Arrays | None] = [None if k in self._lost else both for k in range(n_hosts)]
        for k, answer in enumerate(self._exchange(radio, len(self._level_hosts), t, guard)):
            if answer is None:
                continue
            if _need(answer) != FINAL:
                raise FormflightError(f"agents: host {k} asks for {_need(answer)} after the guard")
            out[self._hosts[k]] = answer.arrays[4]
        return out

    def _exchange(self, radio: Radio, phase: int, t: float,
                  arrays: list[Arrays | None]) -> list[Message | None]:  # fmt: skip
        """One phase: carried to the hosts not lost, their publications into the packets."""
        arrays = [None if k in self._lost else a for k, a in enumerate(arrays)]
        got = self._transport.exchange(self._tick, phase, t, arrays)
        self._gone.mark(self._transport.lost(), t)  # a host lost in this phase answered None
        lost_packets(radio, self._gone.drones(), self._last)
        answers = [a for a in got if a is not None]
        self.phase_messages += len(answers)
        if len(self._lost) == len(self._hosts):
            raise FormflightError("agents: every agent host is lost")
        if not answers:
            return got
        self._follow_links(radio, answers)
        # One table for all hosts: they own disjoint drones, so one publish per field
        # mask writes what one per host and mask would.
        publish_table(radio, np.concatenate([a.arrays[0] for a in answers]))
        ages = np.concatenate([a.arrays[1] for a in answers])
        if ages.shape[0]:  # a level's packets acted on: their ages, in level order
            radio.stats.ages.append(ages[np.argsort(ages[:, 0], kind="stable"), 1])
        return got

    def _follow_links(self, radio: Radio, answers: list[Message]) -> None:
        """Listen on the links the hosts' planners now listen on, if they changed."""
        versions = {int(a.arrays[2][0, 1]) for a in answers}
        if len(versions) != 1:
            raise FormflightError(f"agents: the hosts fly different trees ({versions})")
        (version,) = versions
        if version == self._links_version:
            return
        if self._level_hosts is not None:  # the levels called were those of the first tree
            raise FormflightError("agents: the tree changed in a run called by level")
        table = next(a.arrays[3] for a in answers if a.arrays[3].shape[0])
        self._links, _ = follow_links(table)
        self._links_version = version
        self._rows = host_rows(self._links, self._hosts)
        radio.listen(self._links.receiver, self._links.sender, self._links)


class LostHosts:
    """The agent hosts the network lost, and what their drones fly: the coordinator's
    record of them (lockstep and real time alike)."""

    def __init__(self, scenario: Scenario, hosts: Sequence[np.ndarray]) -> None:
        self._hosts = hosts
        self.hosts: set[int] = set()
        self.events: list[Event] = []
        self._since = np.full(scenario.n_drones, np.inf)
        self._to_tell: list[int] = []
        self._rules = ContactRules.of(scenario.communication)
        self._dt = scenario.simulation.dt_planner

    def mark(self, lost: set[int], t: float) -> None:
        """Mark the drones of the hosts in ``lost`` not marked yet, with their events."""
        for h in sorted(lost - self.hosts):
            self.hosts.add(h)
            for d in self._hosts[h]:
                self._since[d] = t
                self._to_tell.append(int(d))
                detail = f"agent host {h}: its liveliness token is gone"
                self.events.append(Event(t, HOST_LOST, int(d), detail))

    def notice(self) -> np.ndarray:
        """The lost drones not told to the hosts yet ``(M, 1)``: told now."""
        told, self._to_tell = self._to_tell, []
        return np.asarray(told, dtype=float).reshape(-1, 1)

    def drones(self) -> np.ndarray:
        """The drones of every lost host."""
        if not self.hosts:
            return np.zeros(0, dtype=np.int64)
        return np.concatenate([self._hosts[h] for h in sorted(self.hosts)])

    def failsafe(self, last: np.ndarray, drones: np.ndarray, t: float) -> np.ndarray:
        """What a vehicle whose agent is gone flies ``(K, 4)``: its last setpoint (of
        ``last``) for ``hold_after``, then down at ``land_speed`` (``ContactRules``), as
        the others predict a drone they no longer hear."""
        sp = last[drones].copy()
        down = t - self._since[drones] >= self._rules.hold_after - 1e-9
        sp[down, L.SP_Z] -= self._rules.land_speed * self._dt
        return sp


def _need(answer: Message) -> int:
    """What a host's answer asks for next (``agent.PACKETS`` ... ``agent.ROUND``)."""
    return int(answer.arrays[2][0, 0])


def lost_packets(radio: Radio, gone: np.ndarray, last: np.ndarray) -> None:
    """The lost drones' packets of this tick: left the formation, holding their setpoint."""
    if gone.size:
        radio.publish(gone, plan=last[gone], status=np.full(gone.size, OUT))


def follow_links(table: np.ndarray) -> tuple[Links, np.ndarray]:
    """The links a host reported (receiver, sender, watched per row), and the watched rows."""
    links = Links(table[:, 0].astype(np.int64), table[:, 1].astype(np.int64))
    return links, np.flatnonzero(table[:, 2] > 0)


def packets_on(radio: Radio, rows: np.ndarray) -> np.ndarray:
    """The packets held on link ``rows``, one row each: row, sender, sent_at, the fields."""
    heard = radio.receive(rows)
    values = {name: getattr(heard, name) for name, _ in PACKET_FIELDS}
    head = np.column_stack([rows.astype(float), heard.sender.astype(float), heard.sent_at])
    return np.column_stack([head, columns(values, PACKET_FIELDS)])


def host_rows(links: Links, hosts: Sequence[np.ndarray]) -> list[np.ndarray]:
    """The link rows each host's drones receive on, host by host."""
    return [np.flatnonzero(np.isin(links.receiver, h)) for h in hosts]


def packets_by_host(radio: Radio, rows: Sequence[np.ndarray]) -> list[np.ndarray]:
    """``packets_on`` for each host's link ``rows``, read in one pass over all of them (a
    read per host and phase was 40 % of a lockstep tick's work in the coordinator)."""
    if not rows:
        return []
    table = packets_on(radio, np.concatenate(rows))
    return np.split(table, np.cumsum([r.size for r in rows])[:-1])


def publish_table(radio: Radio, table: np.ndarray) -> None:
    """Put a host's publications (``PUBLISHED_FIELDS`` rows) into its drones' packets."""
    if table.shape[0] == 0:
        return
    for mask in np.unique(table[:, 1]).astype(np.int64):  # each call as the host made it
        rows = table[table[:, 1] == mask]
        values = split(rows[:, 2:], PUBLISHED_FIELDS)
        present = {n: values[n] for i, (n, _) in enumerate(PUBLISHED_FIELDS) if mask >> i & 1}
        radio.publish(rows[:, 0].astype(np.int64), **present)
