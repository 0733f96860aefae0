"""The agents' benchmark: lockstep runs over zenoh timed, and how fast a lost host is noticed.

``lockstep_times`` flies a scenario with its drones' logic in agent processes
(``distributed``) and times the hosts' start and the flight; ``detection_times``
starts hosts, kills (``SIGKILL``) or hangs (``SIGSTOP``) one and times until the
coordinator is told; ``realtime_runs`` flies in real time and keeps each run's
timings. ``formflight bench-agents`` runs them, medians of repeats.
"""

from __future__ import annotations

import os
import signal
import statistics
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from formflight.distributed.coordinator import LockstepPlanner, split_drones
from formflight.distributed.realtime import RealtimePlanner, realtime_scenario
from formflight.distributed.zenoh_transport import ZenohTransport
from formflight.io.scenario import Scenario
from formflight.simulation.run import run

# How long a detection waits before it gives up [s].
DETECT_WAIT_S = 10.0


@dataclass(frozen=True)
class LockstepTime:
    """One configuration's start and flight wall times [s], every repeat."""

    name: str
    drones: int
    processes: int
    simulated_s: float
    start_s: list[float]
    flight_s: list[float]

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second of the flight, from the median."""
        return self.simulated_s / statistics.median(self.flight_s)

    @property
    def total_s(self) -> float:
        """Median of start plus flight [s]."""
        return statistics.median(a + b for a, b in zip(self.start_s, self.flight_s, strict=True))


def lockstep_times(name: str, scenario: Scenario, per_host: int, repeats: int) -> LockstepTime:
    """Fly ``scenario`` with ``per_host`` drones per agent process, ``repeats`` times."""
    hosts = split_drones(scenario.n_drones, per_host)
    starts, flights = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        with ZenohTransport(scenario.to_toml(), [d.id for d in scenario.drones], hosts) as tr:
            t1 = time.perf_counter()
            run(scenario, planner=LockstepPlanner(scenario, hosts, tr))
            t2 = time.perf_counter()
        starts.append(t1 - t0)
        flights.append(t2 - t1)
    return LockstepTime(name, scenario.n_drones, len(hosts), scenario.duration, starts, flights)


def detection_times(scenario: Scenario, sig: signal.Signals, repeats: int) -> list[float]:
    """Seconds from ``sig`` to an agent host until the coordinator counts it lost."""
    hosts = split_drones(scenario.n_drones, max(1, scenario.n_drones // 2))
    out = []
    for _ in range(repeats):
        with ZenohTransport(scenario.to_toml(), [d.id for d in scenario.drones], hosts) as tr:
            victim = tr.pids()[1]
            t0 = time.monotonic()
            os.kill(victim, sig)
            try:
                while not tr.lost() and time.monotonic() - t0 < DETECT_WAIT_S:
                    time.sleep(0.0005)
                out.append(min(tr.lost_at.values(), default=float("inf")) - t0)
            finally:
                if sig == signal.SIGSTOP:
                    os.kill(victim, signal.SIGCONT)
    return out


def realtime_runs(scenario: Scenario, per_host: int, repeats: int) -> list[dict[str, Any]]:
    """``scenario`` in real time (``distributed.realtime``), ``repeats`` times: each run's
    timings (``RealtimeStats.summary``) and how far it flew from the in-process run of
    the same information (``realtime_scenario``): whether equal, the largest setpoint
    difference [m]."""
    flown_as = realtime_scenario(scenario)
    oracle = run(flown_as)
    hosts = split_drones(scenario.n_drones, per_host)
    out = []
    for _ in range(repeats):
        with ZenohTransport(flown_as.to_toml(), [d.id for d in flown_as.drones], hosts,
                            realtime=True) as tr:  # fmt: skip
            planner = RealtimePlanner(flown_as, hosts, tr)
            flown = run(flown_as, planner=planner)
            summary = planner.finish().summary()
        gap = float(np.abs(flown.setpoints - oracle.setpoints).max())
        summary["equal_to_oracle"] = bool(np.array_equal(flown.states, oracle.states))
        summary["largest_setpoint_gap_m"] = gap
        out.append(summary)
    return out
