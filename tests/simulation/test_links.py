"""The message layer in the loop: perfect links change nothing, bad ones are survived."""

from __future__ import annotations

import math

import numpy as np
import pytest

import formflight
from formflight.io.schema import CommunicationSpec
from formflight.planning.recovery import RADIO_LOST, SLOT_MOVE

# Lossless, undelayed links at the planner rate, every pair of slots within earshot:
# the knowledge the default (no table) gives every drone, through the link code path.
PERFECT = CommunicationSpec(neighbour_radius=1000.0)


@pytest.mark.parametrize(
    ("name", "coupling"), [("engine-failure", None), ("hierarchical-formation", "loose")]
)
def test_a_perfect_communication_table_flies_bit_for_bit_as_no_table(
    name: str, coupling: str | None
) -> None:
    base = formflight.load_scenario(name)
    if coupling is not None:
        assert base.formation is not None
        base = base.replace(formation=base.formation.model_copy(update={"coupling": coupling}))
    plain = formflight.run(base)
    linked = formflight.run(base.replace(communication=PERFECT))
    np.testing.assert_array_equal(plain.states, linked.states)
    np.testing.assert_array_equal(plain.setpoints, linked.setpoints)
    assert plain.events == linked.events
    # Every packet arrived at once, and every follower acted on this tick's packet.
    assert linked.links is not None and linked.links.lost == 0 and linked.links.late == 0
    assert linked.links.sent == linked.links.delivered and linked.links.age_max_s == 0.0
    assert plain.links is None


def test_the_radio_failure_scenario_detects_the_silent_sub_leader_and_reforms_safely() -> None:
    scenario = formflight.load_scenario("radio-failure")
    comm = scenario.communication
    assert comm is not None
    result = formflight.run(scenario)
    metrics = formflight.summarize(result)
    ids = result.drone_ids
    s1, f1 = ids.index("S1"), ids.index("F1")
    lost = [e for e in result.events if e.kind == RADIO_LOST]
    assert [e.drone for e in lost] == [s1]  # no healthy drone declared silent
    # S1's last packet left at or before 15 s; silence is declared at the first tick
    # after the timeout, so within one planner period of it (plus the last packet's
    # own delay, at most delay + jitter, and its arrival tick).
    dt = scenario.simulation.dt_planner
    latest = 15.0 + comm.heartbeat_timeout + dt + comm.delay + comm.jitter + dt
    assert 15.0 + comm.heartbeat_timeout <= lost[0].time <= latest
    moves = [e for e in result.events if e.kind == SLOT_MOVE]
    assert [e.drone for e in moves] == [f1] and "-> S1" in moves[0].detail
    assert metrics.swarm.collisions == 0
    assert metrics.swarm.min_separation_m > metrics.swarm.collision_distance_m
    failure = metrics.failure
    assert failure is not None and failure.false_alarms == 0
    # The reformed tree holds its shape at the end, and S1 came down where it was.
    assert failure.formation_error_after_m < 0.05
    assert result.status[s1] == formflight.result.LANDED
    links = metrics.links
    assert links is not None and 0.9 < links.delivery_ratio < 0.99  # 5 % loss, and S1


def test_link_counts_reach_the_metrics_the_saved_file_and_back(tmp_path: object) -> None:
    scenario = formflight.load_scenario("hierarchical-formation").replace(
        communication=CommunicationSpec(delay=0.06, loss=0.2)
    )
    result = formflight.run(scenario)
    links = result.links
    assert links is not None
    # Each packet is delivered or lost, or still in flight at the end: at most the last
    # two ticks' (a 60 ms delay is under two planner periods) on each link, and a link
    # is an ordered pair of drones.
    in_flight = links.sent - links.delivered - links.lost
    n = scenario.n_drones
    assert 0 <= in_flight <= 2 * n * (n - 1)
    # 20 % independent loss: the delivered share within 4 sigma of 0.8.
    total = links.delivered + links.lost
    share = links.delivered / total
    assert abs(share - 0.8) < 4 * np.sqrt(0.8 * 0.2 / total)
    # A 60 ms delay is used from the second tick after sending: 100 ms at least.
    assert links.age_mean_s >= 0.1 - 1e-9
    swarm = formflight.summarize(result).to_dict()["swarm"]
    assert swarm["messages_sent"] == links.sent and swarm["delivery_ratio"] == share
    path = formflight.save(result, tmp_path / "r.nc")  # type: ignore[operator]
    assert formflight.load(path).links == links


@pytest.mark.parametrize("timeout", [0.25, 1.0])
def test_the_tables_contact_rules_reach_the_planner(timeout: float) -> None:
    # The heartbeat timeout of [communication] (not the default 0.5 s) sets when the silent
    # drone is declared. Undelayed, lossless links: S1's last packet leaves at the last
    # planner tick before its radio fails; it is declared at the first tick more than the
    # timeout after that.
    base = formflight.load_scenario("radio-failure")
    scenario = base.replace(communication=CommunicationSpec(heartbeat_timeout=timeout))
    (fault,) = scenario.radio_failures
    dt = scenario.simulation.dt_planner
    last = (math.ceil(fault.time / dt - 1e-9) - 1) * dt
    expected = (math.floor((last + timeout) / dt + 1e-9) + 1) * dt
    result = formflight.run(scenario)
    (lost,) = [e for e in result.events if e.kind == RADIO_LOST]
    assert lost.drone == fault.drone and lost.time == pytest.approx(expected, abs=1e-9)
