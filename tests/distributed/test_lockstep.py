"""Lockstep: the formation flown with its drones' logic on agents equals the in-process run,
bit for bit, whatever the hosts, repeats and losses of phase messages.

The in-process run is the oracle: the same scenario and seed through ``formflight.run``
with the planner in one object. In-process transports test the protocol on the whole
flight; ``tests/distributed/test_processes.py`` does it with real processes over zenoh.
"""

from __future__ import annotations

import tomllib
from collections.abc import Sequence

import numpy as np
import pytest

import formflight
from formflight.distributed.agent import PACKET_COLUMNS, AgentGroup, Unsupported
from formflight.distributed.coordinator import (
    DirectTransport,
    LockstepPlanner,
    host_planner,
    split_drones,
)
from formflight.distributed.wire import PHASE, Message
from formflight.result import SimResult
from formflight.simulation.messages import link_settings

ARRAYS = ("states", "setpoints", "inputs", "rotor_thrusts", "status", "touchdown_time")


def same_run(a: SimResult, b: SimResult) -> None:
    for name in ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert a.events == b.events
    assert a.links == b.links
    assert formflight.summarize(a).to_dict() == formflight.summarize(b).to_dict()


@pytest.fixture(scope="module")
def scenario() -> formflight.Scenario:
    return formflight.load_scenario("hierarchical-formation")


@pytest.fixture(scope="module")
def in_process(scenario: formflight.Scenario) -> SimResult:
    return formflight.run(scenario)


def lossy(name: str) -> formflight.Scenario:
    """Built-in ``name`` over links with delay, jitter and 10 % loss (its own heartbeats)."""
    tables = tomllib.loads(formflight.load_scenario(name).to_toml())
    tables["communication"] = {"delay": 0.02, "jitter": 0.02, "loss": 0.1,
                               "heartbeat_timeout": 0.5}  # fmt: skip
    return formflight.scenario_from_dict(tables, source=f"{name}, lossy")


def scenario_of(name: str) -> formflight.Scenario:
    base, _, links = name.partition("+")
    return lossy(base) if links == "lossy" else formflight.load_scenario(base)


_RUNS: dict[str, SimResult] = {}


def flown_here(name: str) -> SimResult:
    """Scenario ``name`` flown in one process (the oracle), once per test session."""
    if name not in _RUNS:
        _RUNS[name] = formflight.run(scenario_of(name))
    return _RUNS[name]


@pytest.mark.parametrize(
    ("name", "per_host"),
    [
        ("hierarchical-formation", 10),
        ("hierarchical-formation", 5),
        ("hierarchical-formation", 3),
        ("hierarchical-formation", 1),
        ("hierarchical-formation+lossy", 5),
        ("hierarchical-formation+lossy", 1),
        ("engine-failure", 5),
        ("engine-failure", 1),
        ("engine-failure+lossy", 3),
        ("leader-failure", 4),
        ("radio-failure", 5),
        ("radio-failure", 1),
        ("moving-platform-landing", 5),
        ("moving-platform-landing+lossy", 2),
    ],
)
def test_the_lockstep_run_equals_the_in_process_run(name: str, per_host: int) -> None:
    scenario = scenario_of(name)
    hosts = split_drones(scenario.n_drones, per_host)
    planner = LockstepPlanner(scenario, hosts, DirectTransport(scenario, hosts))
    flown = formflight.run(scenario, planner=planner)
    same_run(flown, flown_here(name))
    if "failure" in name:  # the failure was noticed and the tree reformed
        assert any(e.kind == "slot_move" for e in flown.events)
    if "landing" in name:  # every drone came down on the deck
        assert flown.on_deck is not None and flown.on_deck.all()
    if "lossy" in name or name == "radio-failure":
        assert flown.links is not None and flown.links.lost > 0  # the links did lose packets


class Stuttering(DirectTransport):
    """Every phase message goes twice, and some answers are lost and asked for again."""

    def exchange(self, tick: int, phase: int, time: float,
                 arrays: Sequence[tuple[np.ndarray, ...]]) -> list[Message]:  # fmt: skip
        first = super().exchange(tick, phase, time, arrays)
        again = super().exchange(tick, phase, time, arrays)  # a repeat: the kept answers
        for a, b in zip(first, again, strict=True):
            assert a is b
        if (tick + phase) % 7 == 0 and phase > 0:  # an older phase arrives late: ignored
            for h, group in enumerate(self.groups):
                if arrays[h] is not None:  # by level, a host is sent only some phases
                    assert group.handle(Message(PHASE, h, tick, phase - 1, time, ())) is None
        return again


def test_repeated_and_late_phase_messages_change_nothing(
    scenario: formflight.Scenario, in_process: SimResult
) -> None:
    hosts = split_drones(scenario.n_drones, 4)
    planner = LockstepPlanner(scenario, hosts, Stuttering(scenario, hosts))
    same_run(formflight.run(scenario, planner=planner), in_process)


@pytest.mark.parametrize("per_host", [1, 4])
def test_a_formation_over_perfect_links_calls_each_host_only_at_its_levels(
    scenario: formflight.Scenario, in_process: SimResult, per_host: int
) -> None:
    hosts = split_drones(scenario.n_drones, per_host)
    planner = LockstepPlanner(scenario, hosts, DirectTransport(scenario, hosts))
    same_run(formflight.run(scenario, planner=planner), in_process)
    levels = host_planner(scenario).levels
    # Per tick: each host at every level that holds one of its drones, then the guard.
    at_levels = sum(len({k for k, h in enumerate(hosts) if set(h) & set(level.tolist())})
                    for level in levels)  # fmt: skip
    ticks = round(scenario.duration / scenario.simulation.dt_planner)
    assert planner.phase_messages == ticks * (at_levels + len(hosts))


def test_a_lost_leader_host_flies_the_same_called_by_level_or_phase_by_phase(
    scenario: formflight.Scenario,
) -> None:
    # From tick 100 no host is called at the leader's level: the others fly on alike.
    hosts = split_drones(scenario.n_drones, 1)

    def flown(by_level: bool) -> SimResult:
        transport = DirectTransport(scenario, hosts, lose={0: 100})
        planner = LockstepPlanner(scenario, hosts, transport)
        if not by_level:
            planner._level_hosts = None  # noqa: SLF001
            for group in transport.groups:
                group.by_level = False
        return formflight.run(scenario, planner=planner)

    by_level = flown(True)
    same_run(by_level, flown(False))
    assert ("host_lost", 0) in [(e.kind, e.drone) for e in by_level.events]


def test_a_host_called_past_a_level_of_its_own_refuses_it(scenario: formflight.Scenario) -> None:
    planner = host_planner(scenario)
    level_one = int(planner.levels[1][0])
    group = AgentGroup(planner, [level_one])
    assert group.by_level
    # A tick's first message with the arrays of a first phase, at level 2.
    states = np.zeros((1, 12))
    packets = np.zeros((0, PACKET_COLUMNS))
    with pytest.raises(formflight.FormflightError, match="level 1 of this host was not called"):
        group.handle(Message(PHASE, 0, 0, 2, 0.0, (states, packets, np.zeros((0, 1)))))
    guard = len(planner.levels)
    with pytest.raises(formflight.FormflightError, match="guard was called before"):
        group.handle(Message(PHASE, 0, 1, guard, 0.0, (np.zeros((10, 4)), np.zeros((10, 4)))))


def test_a_formation_that_recovers_or_lands_is_called_phase_by_phase() -> None:
    for name in ("engine-failure", "moving-platform-landing", "hierarchical-formation+lossy"):
        scenario = scenario_of(name)
        group = AgentGroup(host_planner(scenario), [0], link_settings(scenario))
        assert not group.by_level, name


def test_an_agent_computes_only_its_own_drones(scenario: formflight.Scenario) -> None:
    # Drones not owned keep the rows they were built with: nothing computes them.
    hosts = split_drones(scenario.n_drones, 5)
    transport = DirectTransport(scenario, hosts)
    planner = LockstepPlanner(scenario, hosts, transport)
    flown = formflight.run(scenario, planner=planner)
    start = np.array([[*d.initial_position, d.initial_yaw] for d in scenario.drones])
    for group in transport.groups:
        others = ~group.owned
        assert np.array_equal(group.planner._target[others], start[others, :3])  # noqa: SLF001
        mine = group.drones
        assert np.array_equal(group.planner.current[mine], flown.setpoints[-1, mine])


def test_a_group_is_refused_what_it_cannot_run() -> None:
    with pytest.raises(Unsupported, match="WaypointPlanner"):
        host_planner(formflight.load_scenario("step-response"))
    group = AgentGroup(host_planner(formflight.load_scenario("hierarchical-formation")), [0])
    with pytest.raises(formflight.FormflightError, match="phase message expected"):
        group.handle(Message(99, 0, 0, 0, 0.0))


def test_a_lost_host_lands_by_its_failsafe_and_the_others_reform_around_it() -> None:
    scenario = formflight.load_scenario("engine-failure")
    hosts = split_drones(scenario.n_drones, 1)
    s2 = [d.id for d in scenario.drones].index("S2")
    lost_tick = 100  # t = 5 s, long before S1's rotor fails
    runs = [
        formflight.run(scenario, planner=LockstepPlanner(
            scenario, hosts, DirectTransport(scenario, hosts, lose={s2: lost_tick})))
        for _ in range(2)
    ]  # fmt: skip
    flown = runs[0]
    same_run(runs[1], flown)  # a loss at the same tick flies the same
    t_lost = lost_tick * scenario.simulation.dt_planner
    kinds = [(e.kind, e.drone) for e in flown.events if e.time <= t_lost + 0.1]
    assert ("host_lost", s2) in kinds and ("agent_lost", s2) in kinds
    # S2's slot is taken by one of its children, at the next tick.
    moves = [e for e in flown.events if e.kind == "slot_move" and e.time <= t_lost + 0.1]
    assert moves and "-> S2" in moves[0].detail
    # Its vehicle holds its setpoint for hold_after, then goes down at land_speed.
    rules = formflight.planning.radio.ContactRules.of(scenario.communication)
    t = flown.time
    sp = flown.setpoints[:, s2]
    after = t > t_lost + 1e-9
    assert np.ptp(sp[after, :2], axis=0).max() == 0.0
    hold = after & (t < t_lost + rules.hold_after - 1e-9)
    z = sp[hold, 2]
    assert np.all(z == z[0])
    descending = (t > t_lost + rules.hold_after + 0.2) & (t < t_lost + rules.hold_after + 2.0)
    rate = np.polyfit(t[descending], sp[descending, 2], 1)[0]  # steps of one planner tick
    assert rate == pytest.approx(-rules.land_speed, rel=0.05)
    assert flown.status[s2] == formflight.result.LANDED
    assert formflight.summarize(flown).swarm.collisions == 0
