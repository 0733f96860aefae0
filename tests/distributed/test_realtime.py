"""Real time: the physics paced to the wall clock, each agent host on its own timer.

The oracle is the in-process run of ``realtime_scenario(scenario)``: the same scenario
with one planner period more delay on every link, which is what real time changes in
the information (a plan reaches the others a period after it is computed). A real-time
run whose every answer meets its deadline must equal it bit for bit; in process the
hosts are called on a virtual clock (``DirectRealtime``), so that this holds for
certain, and a deadline missed on purpose must hold its drones' setpoints.
"""

from __future__ import annotations

import json
import os
import signal
import threading
from pathlib import Path

import numpy as np
import pytest

import formflight
from formflight.distributed.coordinator import split_drones
from formflight.distributed.realtime import (
    DEADLINE,
    DirectRealtime,
    RealtimePlanner,
    RealtimeStats,
    VirtualClock,
    planner_ticks,
    realtime_scenario,
)
from formflight.distributed.zenoh_transport import ZenohTransport
from formflight.io.scenario import scenario_of as scenario_in
from formflight.result import SimResult
from formflight.studies.bench import formation_scenario
from tests.cli.test_cli import ff
from tests.distributed.test_lockstep import same_run, scenario_of


def fly_direct(
    scenario: formflight.Scenario, per_host: int, late: dict[int, set[int]] | None = None
) -> tuple[SimResult, RealtimePlanner]:
    hosts = split_drones(scenario.n_drones, per_host)
    clock = VirtualClock()
    planner = RealtimePlanner(scenario, hosts, DirectRealtime(scenario, hosts, clock, late),
                              clock=clock, sleep=clock.sleep)  # fmt: skip
    return formflight.run(scenario, planner=planner), planner


def test_the_realtime_scenario_adds_one_planner_period_to_every_delay() -> None:
    base = scenario_of("radio-failure")
    rt = realtime_scenario(base)
    dt = base.simulation.dt_planner
    assert rt.communication is not None and base.communication is not None
    assert rt.communication.delay == pytest.approx(base.communication.delay + dt, abs=0)
    assert rt.communication.jitter == base.communication.jitter
    perfect = realtime_scenario(formflight.load_scenario("hierarchical-formation"))
    assert perfect.communication is not None and perfect.communication.delay == dt
    assert perfect.communication.loss == 0.0


@pytest.mark.parametrize(
    ("name", "per_host"),
    [
        ("hierarchical-formation", 5),
        ("hierarchical-formation+lossy", 2),
        ("engine-failure", 1),
        ("leader-failure", 5),
        ("radio-failure", 2),
        ("moving-platform-landing", 3),
    ],
)
def test_on_time_real_time_equals_the_in_process_run_a_period_later(
    name: str, per_host: int
) -> None:
    scenario = realtime_scenario(scenario_of(name))
    flown, planner = fly_direct(scenario, per_host)
    same_run(flown, formflight.run(scenario))
    stats = planner.finish()
    ticks = planner_ticks(scenario)
    assert stats.exact
    assert all(h.ticks == ticks and h.on_time == ticks for h in stats.hosts)
    if "failure" in name:  # noticed and reformed, a period later than in one process
        assert any(e.kind == "slot_move" for e in flown.events)
    if "landing" in name:
        assert flown.on_deck is not None and flown.on_deck.all()


def test_a_missed_deadline_holds_the_drones_setpoints_for_the_period() -> None:
    scenario = realtime_scenario(formflight.load_scenario("hierarchical-formation"))
    dt = scenario.simulation.dt_planner
    reference = formflight.run(scenario)
    # Host 0 (the leader and its first followers) misses two deadlines at 8.0 s, just
    # after its waypoint changes, where its drones move every tick.
    k = round(8.0 / dt) + 2
    flown, planner = fly_direct(scenario, 5, late={0: {k, k + 1}})
    stats = planner.finish()
    assert [h.deadline_misses for h in stats.hosts] == [2, 0]
    assert [h.late_answers for h in stats.hosts] == [2, 0]
    t = flown.time
    at = [int(np.flatnonzero(np.isclose(t, j * dt))[0]) for j in (k - 1, k, k + 1)]
    mine = np.arange(5)
    # Before the miss the run is the oracle's; at the miss host 0's drones fly the
    # setpoint of the tick before, where the oracle's move on.
    assert np.array_equal(flown.states[: at[1]], reference.states[: at[1]])
    assert np.array_equal(flown.setpoints[at[1], mine], flown.setpoints[at[0], mine])
    assert not np.array_equal(reference.setpoints[at[1], mine], reference.setpoints[at[0], mine])
    # The late answer of tick k is the newest at k + 1: flown then, a period late.
    assert np.array_equal(flown.setpoints[at[2], mine], reference.setpoints[at[1], mine])
    # Nothing breaks: every drone ends in its slot as in the oracle, within a few cm.
    end = np.abs(flown.states[-1, :, :3] - reference.states[-1, :, :3]).max()
    assert end < 0.05


def test_a_deadline_outside_the_period_is_refused() -> None:
    scenario = realtime_scenario(formflight.load_scenario("hierarchical-formation"))
    clock = VirtualClock()
    hosts = split_drones(scenario.n_drones, 5)
    with pytest.raises(formflight.FormflightError, match="deadline 1.5"):
        RealtimePlanner(scenario, hosts, DirectRealtime(scenario, hosts, clock), deadline=1.5)
    assert 0 < DEADLINE < 1


# -- real processes over zenoh -----------------------------------------------------------


def flown_over_zenoh(scenario: formflight.Scenario, per_host: int, runs: list[str],
                     strike: tuple[float, int, signal.Signals] | None = None,
                     ) -> tuple[SimResult, RealtimeStats, set[int]]:  # fmt: skip
    """``scenario`` in real time with ``per_host`` drones per process; ``strike``: at
    that wall time [s] after the start, send host ``h`` the signal. Also the hosts lost
    by the end of the flight."""
    hosts = split_drones(scenario.n_drones, per_host)
    with ZenohTransport(scenario.to_toml(), [d.id for d in scenario.drones], hosts,
                        realtime=True) as transport:  # fmt: skip
        runs.append(transport.run_id)
        planner = RealtimePlanner(scenario, hosts, transport)
        timer = None
        if strike is not None:
            after, h, sig = strike
            timer = threading.Timer(after, os.kill, (transport.pids()[h], sig))
            timer.start()
        try:
            flown = formflight.run(scenario, planner=planner)
        finally:
            if timer is not None:
                timer.cancel()
        stats = planner.finish()
        lost = transport.lost()
    return flown, stats, lost


def test_ten_agent_processes_in_real_time_keep_their_record_and_the_oracle(
    runs: list[str],
) -> None:
    scenario = realtime_scenario(formation_scenario(10, 5.0, False))
    oracle = formflight.run(scenario)
    flown, stats, _ = flown_over_zenoh(scenario, 1, runs)
    ticks = planner_ticks(scenario)
    for h in stats.hosts:  # every tick answered by its deadline, or counted missed
        assert h.ticks == ticks
        assert h.on_time + h.deadline_misses == ticks
        assert h.late_answers <= h.deadline_misses
    misses = sum(h.deadline_misses + h.missed_states for h in stats.hosts)
    summary = stats.summary()
    # Both ways, every message that came: states to the hosts, answers back.
    assert summary["messages"] >= 2 * ticks * 10 - misses
    assert 0 <= summary["latency_ms"]["p50"] <= summary["latency_ms"]["p99"]
    if stats.exact:
        same_run(flown, oracle)
    else:
        # Each missed period holds a drone at most one travel step (max_speed * dt) behind;
        # the slots are reached in the end all the same.
        step = scenario.formation.max_speed * scenario.simulation.dt_planner  # type: ignore[union-attr]
        gap = np.abs(flown.setpoints - oracle.setpoints).max()
        assert gap <= step * (1 + misses)
    assert np.abs(flown.states[-1, :, :3] - oracle.states[-1, :, :3]).max() < 0.1
    assert formflight.summarize(flown).swarm.collisions == 0


def test_a_host_killed_in_real_time_is_noticed_and_its_drones_fly_their_failsafe(
    runs: list[str],
) -> None:
    scenario = realtime_scenario(formation_scenario(10, 5.0, False))
    flown, stats, lost_hosts = flown_over_zenoh(scenario, 5, runs, (1.5, 1, signal.SIGKILL))
    assert lost_hosts == {1}
    lost = {e.drone for e in flown.events if e.kind == "host_lost"}
    assert lost == set(range(5, 10))
    when = min(e.time for e in flown.events if e.kind == "host_lost")
    gone = int(np.flatnonzero(flown.time >= when + 0.2)[0])
    # Held, then down at land_speed (ContactRules): never up again after the loss.
    z = flown.setpoints[gone:, 5:, 2]
    assert np.all(np.diff(z, axis=0) <= 1e-12)
    assert stats.hosts[1].ticks < planner_ticks(scenario)  # nothing sent once lost
    assert formflight.summarize(flown).swarm.collisions == 0


def test_run_distributed_realtime_writes_the_run_and_its_timings(tmp_path: Path) -> None:
    path = tmp_path / "short.toml"
    path.write_text(formation_scenario(6, 3.0, False).to_toml())
    res = ff("run-distributed", str(path), "--realtime", "--agents-per-process", "3",
             "--out", str(tmp_path / "out"), "--json")  # fmt: skip
    assert res.returncode == 0, res.stderr
    timings = json.loads(res.stdout)["agents"]["realtime"]
    ticks = planner_ticks(formation_scenario(6, 3.0, False))
    assert timings["ticks"] == [ticks, ticks]
    assert set(timings["latency_ms"]) == {"p50", "p99", "max"}
    flown = formflight.load(tmp_path / "out/result.nc")
    comm = scenario_in(flown).communication
    assert comm is not None and comm.delay == pytest.approx(0.05)  # the period added
    assert np.isfinite(flown.states).all()
