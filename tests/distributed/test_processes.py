"""The agents as real processes over zenoh on loopback: the same run, lost messages, a host
killed or hung, the coordinator gone, and no process left behind.

Every process runs in its own process group and is ended on every path
(``ZenohTransport.close``: SIGTERM, then SIGKILL); each test checks that none is left.
"""

from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import formflight
from formflight.distributed.coordinator import LockstepPlanner, split_drones
from formflight.distributed.zenoh_transport import AgentLost, ZenohTransport, end_processes
from formflight.io.results import save
from tests.cli.test_cli import ff
from tests.distributed.conftest import hosts_of
from tests.distributed.test_lockstep import same_run
from tests.processes import end_group

pytest.importorskip("zenoh")


@pytest.fixture(scope="module")
def scenario() -> formflight.Scenario:
    return formflight.load_scenario("hierarchical-formation")


@pytest.fixture(scope="module")
def in_process(scenario: formflight.Scenario) -> formflight.SimResult:
    return formflight.run(scenario)


def fly(
    scenario: formflight.Scenario, per_host: int, runs: list[str], env: dict[str, str] | None = None
) -> tuple[formflight.SimResult, ZenohTransport]:
    hosts = split_drones(scenario.n_drones, per_host)
    with ZenohTransport(scenario.to_toml(), [d.id for d in scenario.drones], hosts,
                        env=env) as transport:  # fmt: skip
        runs.append(transport.run_id)
        result = formflight.run(scenario, planner=LockstepPlanner(scenario, hosts, transport))
    return result, transport


def test_ten_drones_as_ten_processes_fly_the_in_process_run(
    scenario: formflight.Scenario, in_process: formflight.SimResult, runs: list[str]
) -> None:
    result, transport = fly(scenario, 1, runs)
    assert len(transport.hosts) == 10
    same_run(result, in_process)
    # Called by level: each host once a tick at its drone's level, then the guard put
    # once for all (every resend is counted apart).
    ticks = round(scenario.duration / scenario.simulation.dt_planner)
    assert transport.sends == ticks * (10 + 1)


def test_lost_phase_messages_are_sent_again_and_change_nothing(
    scenario: formflight.Scenario, in_process: formflight.SimResult, runs: list[str]
) -> None:
    result, transport = fly(scenario, 5, runs, env={"FORMFLIGHT_DROP_PHASES": "300"})
    assert transport.resends > 0  # the hosts did drop some
    same_run(result, in_process)


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGSTOP], ids=["killed", "hung"])
def test_a_host_killed_or_hung_is_noticed_its_drones_land_and_the_rest_reform(
    runs: list[str], sig: signal.Signals
) -> None:
    scenario = formflight.load_scenario("engine-failure")
    hosts = split_drones(scenario.n_drones, 5)  # host 1: F2 .. F6
    with ZenohTransport(scenario.to_toml(), [d.id for d in scenario.drones], hosts) as transport:
        runs.append(transport.run_id)
        victim = transport.pids()[1]
        planner = LockstepPlanner(scenario, hosts, transport)
        signalled: list[float] = []

        def strike() -> None:
            signalled.append(time.monotonic())
            os.kill(victim, sig)

        timer = threading.Timer(1.5, strike)
        timer.start()
        try:
            flown = formflight.run(scenario, planner=planner)
        finally:
            timer.cancel()
            if sig == signal.SIGSTOP:
                os.kill(victim, signal.SIGCONT)
        assert transport.lost() == {1}  # before the end ends the others
    noticed = min(transport.lost_at.values()) - signalled[0]
    if sig == signal.SIGKILL:  # the connection closes: far sooner than the 1 s lease
        assert noticed < 0.5
    else:  # a hung process keeps its connection until the lease runs out
        assert 0.5 < noticed < 3.0
    lost = {e.drone for e in flown.events if e.kind == "host_lost"}
    assert lost == {i for i, d in enumerate(scenario.drones) if d.id in ("F2", "F3", "F4",
                                                                          "F5", "F6")}  # fmt: skip
    assert {e.drone for e in flown.events if e.kind == "agent_lost"} == lost
    assert formflight.summarize(flown).swarm.collisions == 0


def test_with_stop_on_loss_a_lost_host_ends_the_run_in_one_line(
    scenario: formflight.Scenario, runs: list[str]
) -> None:
    hosts = split_drones(scenario.n_drones, 5)
    with ZenohTransport(scenario.to_toml(), [d.id for d in scenario.drones], hosts,
                        stop_on_loss=True) as transport:  # fmt: skip
        runs.append(transport.run_id)
        timer = threading.Timer(1.0, os.kill, (transport.pids()[1], signal.SIGKILL))
        timer.start()
        try:
            with pytest.raises(AgentLost, match=r"agent host 1 \(drones F2, F3, F4, F5, F6\)"):
                formflight.run(scenario, planner=LockstepPlanner(scenario, hosts, transport))
        finally:
            timer.cancel()


COORDINATOR = textwrap.dedent(
    """
    import json, sys, time
    import formflight
    from formflight.distributed.coordinator import split_drones
    from formflight.distributed.zenoh_transport import ZenohTransport
    sc = formflight.load_scenario("hierarchical-formation")
    t = ZenohTransport(sc.to_toml(), [d.id for d in sc.drones], split_drones(10, 5))
    print(json.dumps({"run": t.run_id, "pids": t.pids()}), flush=True)
    time.sleep(120)
    """
)


def test_the_hosts_leave_when_the_coordinator_is_gone(tmp_path: Path) -> None:
    coordinator = subprocess.Popen([sys.executable, "-c", COORDINATOR], stdout=subprocess.PIPE,
                                   text=True, start_new_session=True, cwd=tmp_path)  # fmt: skip
    try:
        started = json.loads(coordinator.stdout.readline())  # type: ignore[union-attr]
        assert len(hosts_of(started["run"])) == 2
        os.killpg(coordinator.pid, signal.SIGKILL)  # no clean-up of its own
        coordinator.wait(10)
        deadline = time.monotonic() + 20.0
        while hosts_of(started["run"]) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not hosts_of(started["run"])
    finally:
        end_group(coordinator)
        for pid in hosts_of(started["run"]) if "started" in locals() else []:
            os.kill(pid, signal.SIGKILL)


def test_run_distributed_writes_what_run_writes(tmp_path: Path) -> None:
    there = ff("run-distributed", "hierarchical-formation", "--agents-per-process", "5",
               "--out", str(tmp_path / "agents"), "--json")  # fmt: skip
    assert there.returncode == 0, there.stderr
    assert json.loads(there.stdout)["agents"]["processes"] == 2
    here = ff("run", "hierarchical-formation", "--out", str(tmp_path / "one"))
    assert here.returncode == 0, here.stderr
    assert (tmp_path / "agents/metrics.json").read_text() == (
        tmp_path / "one/metrics.json"
    ).read_text()
    a = formflight.load(tmp_path / "agents/result.nc")
    b = formflight.load(tmp_path / "one/result.nc")
    same_run(a, b)
    assert np.array_equal(a.time, b.time)


@pytest.mark.parametrize("name", ["engine-failure", "radio-failure", "moving-platform-landing"])
def test_failures_and_the_landing_fly_on_agent_processes(runs: list[str], name: str) -> None:
    scenario = formflight.load_scenario(name)
    result, _ = fly(scenario, 5, runs)
    same_run(result, formflight.run(scenario))
    if "failure" in name:
        assert [e.kind for e in result.events].count("slot_move") >= 1


def test_what_the_agents_cannot_run_is_one_line_and_exit_2() -> None:
    res = ff("run-distributed", "step-response")
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "run-distributed:" in res.stderr


STUBBORN = textwrap.dedent(
    """
    import signal, subprocess, sys, time
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    print(child.pid, flush=True)
    time.sleep(60)
    """
)


def test_a_process_that_ignores_sigterm_is_killed_after_the_grace_with_its_group() -> None:
    proc = subprocess.Popen([sys.executable, "-c", STUBBORN], stdout=subprocess.PIPE,
                            text=True, start_new_session=True)  # fmt: skip
    try:
        child = int(proc.stdout.readline())  # type: ignore[union-attr]
        start = time.monotonic()
        end_processes([proc], 0.3)
        took = time.monotonic() - start
        assert proc.returncode == -signal.SIGKILL  # SIGTERM ignored: SIGKILL ended it
        assert 0.6 <= took < 5.0  # the grace to end, then the grace after SIGTERM
        deadline = time.monotonic() + 5.0
        while Path(f"/proc/{child}").exists() and time.monotonic() < deadline:
            time.sleep(0.05)  # the group's SIGKILL reached it; init reaps it
        stat = Path(f"/proc/{child}/stat")
        assert not stat.exists() or stat.read_text().rsplit(")", 1)[1].split()[0] == "Z"
    finally:
        end_group(proc)


def test_closing_ends_a_hung_host_by_sigkill_and_a_live_one_by_its_stop_message(
    scenario: formflight.Scenario, runs: list[str]
) -> None:
    hosts = split_drones(scenario.n_drones, 5)
    transport = ZenohTransport(scenario.to_toml(), [d.id for d in scenario.drones], hosts)
    runs.append(transport.run_id)
    live, hung = transport._procs
    os.kill(hung.pid, signal.SIGSTOP)  # SIGTERM stays pending: only SIGKILL ends it
    transport.close()
    assert live.returncode == 0  # left on STOP
    assert hung.returncode == -signal.SIGKILL


def test_hosts_started_elsewhere_from_the_printed_commands_fly_the_in_process_run(
    tmp_path: Path, in_process: formflight.SimResult
) -> None:
    # What a second machine does, on loopback: the coordinator starts no host and
    # prints their commands; they are started by hand, as another program would.
    cmd = [sys.executable, "-m", "formflight", "run-distributed", "hierarchical-formation",
           "--agents-per-process", "5", "--hosts-elsewhere", "--out", str(tmp_path),
           "--json"]  # fmt: skip
    coordinator = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                   text=True, start_new_session=True)  # fmt: skip
    started: list[subprocess.Popen[str]] = []
    try:
        err = coordinator.stderr
        assert err is not None
        assert err.readline() == "waiting for 2 agent processes; start each:\n"
        commands = [shlex.split(err.readline()) for _ in range(2)]
        run_id = commands[0][commands[0].index("--run") + 1]
        assert [c[:5] for c in commands] == [
            ["python", "-m", "formflight.distributed.host", "--connect", commands[0][4]]
        ] * 2
        assert commands[0][4].startswith("tcp/127.0.0.1:")
        assert not hosts_of(run_id)  # the coordinator started none
        for c in commands:
            started.append(subprocess.Popen([sys.executable, *c[1:]], text=True,
                                            start_new_session=True))  # fmt: skip
        stdout, _ = coordinator.communicate(timeout=120)
        assert coordinator.returncode == 0
        assert json.loads(stdout)["agents"]["hosts_lost"] == []
        here = save(in_process, tmp_path / "here.nc")
        same_run(formflight.load(tmp_path / "result.nc"), formflight.load(here))
        for p in started:  # told to stop by the coordinator at the end of the run
            assert p.wait(10) == 0
    finally:
        for p in [coordinator, *started]:
            end_group(p)
