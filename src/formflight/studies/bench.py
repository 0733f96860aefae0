"""``formflight bench``: drone-steps per second of the full loop.

Each size flies a grid of hovering drones that step their setpoints at
t = 0.2 s: nonlinear plant, LQR-I at 200 Hz (or any controller by name:
``smc``, ``pid``, a registered law), mixer, RK4 at 1 ms, the waypoint
planner at 20 Hz and logging at 100 Hz, exactly as ``run`` does for a
scenario. The first run (which compiles, or loads the compiled cache) is
timed apart; the figure is the median of the repeats after it.
"""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import dataclass

from formflight.io.scenario import Scenario, scenario_from_dict
from formflight.simulation.run import run

SIZES = (1, 10, 100, 1_000, 10_000)
# Simulated drone-steps per timed run: large enough that a run lasts about a second.
_TARGET_DRONE_STEPS = 10_000_000


@dataclass(frozen=True)
class BenchResult:
    """Throughput for one swarm size."""

    n_drones: int
    drone_steps_per_s: float
    dt_s: float
    duration_s: float
    repeats: int
    median_wall_s: float
    runs_wall_s: tuple[float, ...]


def grid_scenario(n: int, duration: float) -> Scenario:
    """n drones on a 2 m grid at 5 m, each stepping by (1, 1, 1) m at t = 0.2 s."""
    side = math.ceil(math.sqrt(n))
    drones = []
    for i in range(n):
        x, y = 2.0 * (i % side), 2.0 * (i // side)
        step = {"time": 0.2, "position": [x + 1, y + 1, 6.0]}
        drones.append({"initial_position": [x, y, 5.0], "waypoints": [step]})
    tables = {
        "schema_version": 1,
        "name": f"bench-{n}",
        "duration": duration,
        "simulation": {
            "dt_physics": 0.001,
            "dt_control": 0.005,
            "dt_planner": 0.05,
            "dt_log": 0.01,
        },
        "drones": {"list": drones},
    }
    return scenario_from_dict(tables, source=f"<bench {n}>")


def compile_time(controller: str | None = None) -> float:
    """Wall time of a first, tiny run [s]: compilation, or loading the compiled cache."""
    t0 = time.perf_counter()
    run(grid_scenario(1, 0.25), controller)  # just past the step at 0.2 s
    return time.perf_counter() - t0


def bench(n: int, repeats: int = 3, controller: str | None = None) -> BenchResult:
    """Median drone-steps per second for ``n`` drones over ``repeats`` runs of ``controller``.

    A registered law's parallel loop (``n`` of 200 and more) is compiled, or
    loaded, by an untimed short run first; ``compile_time`` covers the serial one.
    """
    duration = min(10.0, max(1.0, round(_TARGET_DRONE_STEPS / (n * 1000) / 0.05) * 0.05))
    scenario = grid_scenario(n, duration)
    dt = scenario.simulation.dt_physics
    steps = n * round(duration / dt)
    if controller not in (None, "lqr", "smc"):
        run(grid_scenario(n, 0.25), controller)
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run(scenario, controller)
        walls.append(time.perf_counter() - t0)
    med = statistics.median(walls)
    return BenchResult(n, steps / med, dt, duration, repeats, med, tuple(walls))
