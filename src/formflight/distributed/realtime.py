"""Real time: the physics paced to the wall clock, each agent host ticking on its own timer.

The coordinator (``RealtimePlanner``, a ``Planner`` that the unchanged
``simulation.run`` flies) starts each planner tick when the wall clock reaches
it: it sends every host its drones' measurements and the packets their links
hold (``wire.STATE``), takes the answers (``wire.ANSWER``) that come before the
tick's deadline, and flies the newest setpoint it holds of each drone. A host
(``realtime_host``) ticks on its own timer, ``offset`` of a period after each
tick: it runs the tick on the newest state it holds (``AgentGroup.tick_alone``,
with no exchange inside the tick) and answers; a state that comes after its
timer is taken as soon as it comes, until the deadline; one that comes later
is dropped (missed).

What real time changes in the information: a drone's plan, computed during a
tick, reaches the others one planner period later. The run flies the scenario
with that period added to every link's delay (``realtime_scenario``), so that
the coordinator's radio, the link model, delivers each packet once it is
complete. The consequence, tested: when every answer meets its deadline and
every host ticks on the state of its tick, a real-time run equals the
in-process run of ``realtime_scenario(scenario)`` bit for bit; a missed
deadline holds the drone's last setpoint for the period, and its packet
repeats its agent's last publication (as a vehicle's radio repeats what it
last had; before the first, the setpoint it flies is its plan).

Timings (``RealtimeStats``): the latency of every message each way (sent and
received wall time, ``time.time``, comparable on one machine or clocks kept
in step by NTP or PTP), per host the deadlines missed, the answers that came
late, the states that came after its timer or not at all, and the compute time
of its ticks.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from formflight.distributed.agent import VIEW_COLUMNS, AgentGroup, view_rows
from formflight.distributed.coordinator import (
    Arrays,
    LostHosts,
    follow_links,
    host_planner,
    host_rows,
    lost_packets,
    packets_by_host,
    publish_table,
)
from formflight.distributed.wire import (
    ANSWER,
    DONE,
    EVENTS,
    START,
    STATE,
    STATS,
    STOP,
    Message,
    decode,
    encode,
)
from formflight.errors import FormflightError
from formflight.io.scenario import Scenario, scenario_from_dict
from formflight.planning.base import Inbox, Links
from formflight.planning.radio import Radio
from formflight.planning.recovery import RecoveringPlanner, newest_view
from formflight.result import Event
from formflight.simulation.messages import link_settings
from formflight.simulation.run import probe_scenario, run

# A host's timer fires this share of a planner period after each tick (ours).
OFFSET = 0.2
# The coordinator takes a tick's answers until this share of a period after it (ours).
DEADLINE = 0.6
# How far ahead of the first tick the clock's epoch is set, for the START to arrive [s].
START_AHEAD_S = 0.2


def planner_ticks(scenario: Scenario) -> int:
    """How many planner ticks a run of ``scenario`` has (at 0, dt, ... before the end)."""
    return math.ceil(scenario.duration / scenario.simulation.dt_planner - 1e-9)


def realtime_scenario(scenario: Scenario) -> Scenario:
    """``scenario`` with one planner period more delay on every link (the real-time
    information: a plan reaches the others a period after it is computed)."""
    dt = scenario.simulation.dt_planner
    data = scenario.to_dict()
    comm = dict(data.get("communication") or {})
    comm["delay"] = float(comm.get("delay", 0.0)) + dt
    for entry in [*comm.get("drones", []), *comm.get("links", [])]:
        if entry.get("delay") is not None:
            entry["delay"] = float(entry["delay"]) + dt
    data["communication"] = comm
    return scenario_from_dict(data, case=None, source=scenario.source)


class RealtimeTransport(Protocol):
    """Carries the real-time messages: states out, answers in."""

    def start_clock(self, epoch: float, ticks: int) -> None: ...

    def send(self, msg: Message) -> None: ...

    def receive(self, until: float) -> Message | None: ...

    def lost(self) -> set[int]: ...

    def events(self) -> list[Event]: ...

    def host_stats(self, host: int) -> tuple[np.ndarray, np.ndarray] | None: ...


@dataclass
class HostTimes:
    """One host's record: what the coordinator saw of it and what it says of itself."""

    ticks: int = 0  # ticks sent to it
    on_time: int = 0  # answers in by their deadline
    deadline_misses: int = 0  # ticks with no answer by the deadline
    late_answers: int = 0  # answers that came after their deadline
    late_states: int = 0  # states that came after its timer (taken until the deadline)
    missed_states: int = 0  # states that came after the deadline, or never
    compute_s: list[float] = field(default_factory=list)


@dataclass
class RealtimeStats:
    """The timings of a real-time run (``RealtimePlanner.stats``)."""

    hosts: list[HostTimes]
    latency_s: list[float] = field(default_factory=list)  # every message, both ways
    tick_lag_s: list[float] = field(default_factory=list)  # coordinator's start past its tick

    def summary(self) -> dict[str, Any]:
        """Medians and 99th percentiles [ms], and the counts, as plain values."""
        lat = np.asarray(self.latency_s) * 1e3
        lag = np.asarray(self.tick_lag_s) * 1e3
        computes = [c for h in self.hosts for c in h.compute_s]

        def pct(values: np.ndarray, q: float) -> float | None:
            return round(float(np.percentile(values, q)), 4) if values.size else None

        return {
            "messages": int(lat.size),
            "latency_ms": {
                "p50": pct(lat, 50),
                "p99": pct(lat, 99),
                "max": pct(lat, 100),
            },  # fmt: skip
            "coordinator_lag_ms": {"p50": pct(lag, 50), "p99": pct(lag, 99), "max": pct(lag, 100)},
            "compute_ms": {
                "p50": pct(np.asarray(computes) * 1e3, 50),
                "p99": pct(np.asarray(computes) * 1e3, 99),
            },  # fmt: skip
            "deadline_misses": [h.deadline_misses for h in self.hosts],
            "late_answers": [h.late_answers for h in self.hosts],
            "late_states": [h.late_states for h in self.hosts],
            "missed_states": [h.missed_states for h in self.hosts],
            "ticks": [h.ticks for h in self.hosts],
        }

    @property
    def exact(self) -> bool:
        """Every tick of every host on its own state and in by its deadline."""
        return all(h.deadline_misses == 0 and h.late_answers == 0 and h.missed_states == 0
                   for h in self.hosts)  # fmt: skip


class RealtimePlanner:
    """The scenario's formation flown in real time by agent hosts (module docstring).

    Parameters
    ----------
    scenario : Scenario
        The scenario as flown: ``realtime_scenario`` of the user's.
    hosts : sequence of sequence of int
    transport : RealtimeTransport
    deadline : float
        Share of a planner period after each tick that its answers are waited for.
    clock, sleep : callables
        The wall clock [s] and how to wait (tests give a virtual clock).
    """

    def __init__(self, scenario: Scenario, hosts: Sequence[Sequence[int]],
                 transport: RealtimeTransport, deadline: float = DEADLINE,
                 clock: Callable[[], float] = _time.time,
                 sleep: Callable[[float], None] = _time.sleep) -> None:  # fmt: skip
        if not 0.0 < deadline < 1.0:
            raise FormflightError(f"real time: deadline {deadline}: a share of a period, in (0, 1)")
        # The compiled loop loaded now (a probe flight of one drone), not in the first
        # period, which would start the clock a second or two behind.
        run(probe_scenario(scenario, 2 * scenario.simulation.dt_planner))
        planner = host_planner(scenario)
        tree = getattr(planner, "hierarchy", planner)
        # The links flown at the start, then, from the first tick on, with the neighbours'
        # as the hosts' planners listen on links that are not perfect: in that order, so
        # that the radio's links and its draws come as in the in-process run.
        self._links: Links = tree.links
        tree.listen_to_neighbours()
        self._first_links: Links | None = tree.links
        self._watch = np.asarray(tree.watch_rows, dtype=np.int64)
        self._views = isinstance(planner, RecoveringPlanner)
        self._links_version = tree.links_version
        self._hosts = [np.asarray(sorted(h), dtype=np.int64) for h in hosts]
        self._owner = np.zeros(scenario.n_drones, dtype=np.int64)
        for h, drones in enumerate(self._hosts):
            self._owner[drones] = h
        self._transport = transport
        self._deadline = deadline
        self._clock, self._sleep = clock, sleep
        self._dt = scenario.simulation.dt_planner
        self._ticks = planner_ticks(scenario)
        self._last = np.array([[*d.initial_position, d.initial_yaw] for d in scenario.drones])
        self._tick = 0
        self._epoch: float | None = None
        self._newest: dict[int, Message] = {}
        self._applied: dict[int, int] = {}
        self._said: dict[int, np.ndarray] = {}
        self._gone = LostHosts(scenario, self._hosts)
        self.stats = RealtimeStats([HostTimes() for _ in self._hosts])

    @property
    def links(self) -> Links:
        """The formation's links, as the hosts' planners listen to them."""
        return self._links

    @property
    def events(self) -> Sequence[Event]:
        """The hosts' decisions and the hosts lost (``coordinator.HOST_LOST``)."""
        return sorted([*self._transport.events(), *self._gone.events],
                      key=lambda e: (e.time, e.drone))  # fmt: skip

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        """One tick in real time: wait for the wall clock, send, take what comes by the
        deadline; ``(N, 4)`` setpoints."""
        radio, t, k = inbox.radio, inbox.time, self._tick
        if self._epoch is None:
            self._epoch = self._clock() + START_AHEAD_S
            self._transport.start_clock(self._epoch, self._ticks)
        due = self._epoch + t
        now = self._clock()
        if now < due:
            self._sleep(due - now)
        self.stats.tick_lag_s.append(max(0.0, self._clock() - due))
        if self._first_links is not None:
            self._links, self._first_links = self._first_links, None
        radio.listen(self._links.receiver, self._links.sender, self._links)
        self._gone.mark(self._transport.lost(), t)
        notice = self._gone.notice()
        lost_packets(radio, self._gone.drones(), self._last)
        views = (view_rows(newest_view(radio.receive(self._watch), radio.n)) if self._views
                 else np.zeros((0, VIEW_COLUMNS)))  # fmt: skip
        live = [h for h in range(len(self._hosts)) if h not in self._gone.hosts]
        rows_of = host_rows(self._links, [self._hosts[h] for h in live])
        for h, rows, packets in zip(live, rows_of, packets_by_host(radio, rows_of), strict=True):
            arrays: Arrays = (inbox.own_state[self._hosts[h]], packets, notice,
                              self._links.receiver[rows].astype(float).reshape(-1, 1), views,
                              np.array([[self._clock()]]))  # fmt: skip
            self._transport.send(Message(STATE, h, k, 0, t, arrays))
            self.stats.hosts[h].ticks += 1
        waiting = set(live)
        deadline = due + self._deadline * self._dt
        while waiting:
            msg = self._transport.receive(deadline)
            if msg is None:
                break
            self._take(msg, k)
            if msg.tick == k:
                waiting.discard(msg.host)
        for h in waiting:
            self.stats.hosts[h].deadline_misses += 1
        out = self._apply(radio, live)
        self._gone.mark(self._transport.lost(), t)
        gone = self._gone.drones()
        out[gone] = self._gone.failsafe(self._last, gone, t)
        self._tick += 1
        self._last = out.copy()
        return out

    def finish(self) -> RealtimeStats:
        """The timings, with each host's own record asked for (after the run)."""
        for h, times in enumerate(self.stats.hosts):
            if h in self._gone.hosts:
                continue
            record = self._transport.host_stats(h)
            if record is None:
                continue
            counts, latency = record
            times.late_states, times.missed_states = (int(v) for v in counts[0])
            self.stats.latency_s += latency[:, 0].tolist()
        return self.stats

    def _take(self, msg: Message, tick: int) -> None:
        """Keep a host's answer if it is its newest; count it on time or late."""
        if msg.kind != ANSWER or msg.host >= len(self._hosts):
            return
        times = self.stats.hosts[msg.host]
        sent, compute = msg.arrays[5][0]
        self.stats.latency_s.append(self._clock() - sent)
        times.compute_s.append(float(compute))
        if msg.tick == tick:
            times.on_time += 1
        else:
            times.late_answers += 1
        held = self._newest.get(msg.host)
        if held is None or msg.tick > held.tick:
            self._newest[msg.host] = msg

    def _apply(self, radio: Radio, live: list[int]) -> np.ndarray:
        """Publish the newest answers into this tick's packets and fly their setpoints;
        a host with nothing new repeats its last publication."""
        out = self._last.copy()
        ages = []
        changed = None
        for h in live:
            msg = self._newest.get(h)
            if msg is not None and msg.tick > self._applied.get(h, -1):
                self._applied[h] = msg.tick
                self._said[h] = msg.arrays[0]
                ages.append(msg.arrays[1])
                out[self._hosts[h]] = msg.arrays[4]
                if msg.arrays[3].shape[0] and int(msg.arrays[2][0, 1]) > self._links_version:
                    changed = msg
            if h in self._said:
                publish_table(radio, self._said[h])
            else:  # nothing heard from its agent yet: the vehicle says what it flies
                radio.publish(self._hosts[h], plan=self._last[self._hosts[h]])
        if ages:  # in the order the in-process tick reads them: phase, then receiver
            table = np.concatenate(ages)
            radio.stats.ages.append(table[np.lexsort((table[:, 0], table[:, 2])), 1])
        if changed is not None:
            self._links_version = int(changed.arrays[2][0, 1])
            self._links, self._watch = follow_links(changed.arrays[3])
            # Listened to now, within the tick: the packets sent this tick go out on them.
            radio.listen(self._links.receiver, self._links.sender, self._links)
        return out


def answer_state(group: AgentGroup, msg: Message, clock: Callable[[], float]) -> Message:
    """A host's answer to a tick's ``STATE``: its tick, alone (``AgentGroup.tick_alone``),
    stamped with the wall time it is sent and the seconds it took."""
    states, packets, lost, receivers, views, _sent = msg.arrays
    start = _time.perf_counter()
    arrays = group.tick_alone(msg.time, states, packets, lost, receivers, views)
    took = _time.perf_counter() - start
    return Message(ANSWER, group.host, msg.tick, 0, msg.time,
                   (*arrays, np.array([[clock(), took]])))  # fmt: skip


class VirtualClock:
    """A wall clock that moves only when waited on (``DirectRealtime``'s tests)."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        """Move the clock on by ``seconds``."""
        self.now += max(0.0, seconds)


class DirectRealtime:
    """The hosts called in this process on a virtual clock: real time without a network.

    Every answer arrives at once, except those of ``late``: host -> the ticks whose
    answer arrives a whole period late (after the deadline).
    """

    def __init__(self, scenario: Scenario, hosts: Sequence[Sequence[int]], clock: VirtualClock,
                 late: dict[int, set[int]] | None = None) -> None:  # fmt: skip
        links = link_settings(scenario)
        self.groups = [AgentGroup(host_planner(scenario), drones, links) for drones in hosts]
        for h, g in enumerate(self.groups):
            g.host = h
        self._clock = clock
        self._late = late or {}
        self._dt = scenario.simulation.dt_planner
        self._queue: list[tuple[float, int, Message]] = []

    def start_clock(self, epoch: float, ticks: int) -> None:
        """Nothing to tell: the hosts are called on send."""

    def send(self, msg: Message) -> None:
        """The host answers now, or a period late."""
        answer = answer_state(self.groups[msg.host], msg, self._clock)
        at = self._clock() + (self._dt if msg.tick in self._late.get(msg.host, ()) else 0.0)
        self._queue.append((at, len(self._queue), answer))

    def receive(self, until: float) -> Message | None:
        """The first answer due by ``until`` (the clock moved to it), else None at ``until``."""
        due = sorted(q for q in self._queue if q[0] <= until)
        if not due:
            self._clock.sleep(until - self._clock())
            return None
        first = due[0]
        self._queue.remove(first)
        self._clock.sleep(first[0] - self._clock())
        return first[2]

    def lost(self) -> set[int]:
        """None lost here."""
        return set()

    def events(self) -> list[Event]:
        """The first host's record of the planner's decisions."""
        return list(self.groups[0].events)

    def host_stats(self, host: int) -> tuple[np.ndarray, np.ndarray] | None:
        """Nothing late or missed, no latency: the hosts are called on send."""
        return np.zeros((1, 2)), np.zeros((0, 1))


class HostClock:
    """A host's side of real time: its timer, and its record of the states it got."""

    def __init__(self, group: AgentGroup, dt: float, put: Callable[[bytes], None],
                 offset: float = OFFSET, deadline: float = DEADLINE,
                 clock: Callable[[], float] = _time.time) -> None:  # fmt: skip
        self.group = group
        self.dt = dt
        self.put = put
        self.offset, self.deadline = offset, deadline
        self.clock = clock
        self.epoch: float | None = None
        self.ticks = 0
        self.next_tick = 0
        self.states: dict[int, tuple[Message, float]] = {}  # by tick: message, arrival
        self.latency_s: list[float] = []
        self.late_states = 0
        self.missed_states = 0

    def serve(self, get: Callable[[float], bytes | None], stopped: Callable[[], bool],
              idle_s: float) -> int:  # fmt: skip
        """Tick on the timer and answer requests until told to stop; the exit status.

        ``get(timeout)`` is the next message's bytes (None: none in time, or the
        coordinator is gone, as ``stopped`` then says).
        """
        quiet_since = self.clock()
        while True:
            wake = self._wake_at()
            data = get(max(0.0, min(wake, self.clock() + 0.25) - self.clock()))
            if data is None:
                if stopped():
                    return 0
                if self.next_tick >= self.ticks and self.clock() - quiet_since > idle_s:
                    return 0
                self._on_timer()
                continue
            quiet_since = self.clock()
            msg = decode(data)
            if msg.kind == STOP:
                return 0
            self._on_message(msg)
            self._on_timer()

    def _wake_at(self) -> float:
        """When the next thing is due: this tick's timer, or its deadline if waiting."""
        if self.epoch is None or self.next_tick >= self.ticks:
            return self.clock() + 0.25
        k = self.next_tick
        fire = self.epoch + (k + self.offset) * self.dt
        return fire if self.clock() < fire else self.epoch + (k + self.deadline) * self.dt

    def _on_message(self, msg: Message) -> None:
        if msg.kind == START:
            self.epoch, self.ticks = float(msg.arrays[0][0, 0]), int(msg.arrays[0][0, 1])
        elif msg.kind == STATE:
            now = self.clock()
            self.latency_s.append(now - float(msg.arrays[5][0, 0]))
            if msg.tick >= self.next_tick:
                self.states[msg.tick] = (msg, now)
            # An older one came after its deadline: counted missed when that passed.
        elif msg.kind == EVENTS:
            answer = self.group.handle(msg)
            if answer is not None:
                self.put(encode(answer))
        elif msg.kind == STATS:
            record = np.array([[self.late_states, self.missed_states]], dtype=float)
            lat = np.asarray(self.latency_s, dtype=float).reshape(-1, 1)
            self.put(encode(Message(DONE, self.group.host, msg.tick, 0, 0.0, (record, lat))))

    def _on_timer(self) -> None:
        """Run every tick whose timer has fired and whose state is here; count a tick
        whose deadline passed without its state as missed."""
        while self.epoch is not None and self.next_tick < self.ticks:
            k = self.next_tick
            now = self.clock()
            if now < self.epoch + (k + self.offset) * self.dt:
                return
            held = self.states.pop(k, None)
            if held is None:
                if now < self.epoch + (k + self.deadline) * self.dt:
                    return  # not here yet: waited for until the deadline
                self.missed_states += 1
            else:
                msg, arrived = held
                if arrived > self.epoch + (k + self.offset) * self.dt:
                    self.late_states += 1
                self.put(encode(answer_state(self.group, msg, self.clock)))
            self.next_tick += 1
            self.states = {j: m for j, m in self.states.items() if j >= self.next_tick}
