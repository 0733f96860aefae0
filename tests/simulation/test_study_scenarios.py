"""The benchmark's and the reconfiguration study's scenarios, built from tables in Python,
are the scenarios of the files written out by hand (what they were built from before)."""

from __future__ import annotations

import numpy as np

from formflight.io.scenario import parse_scenario
from formflight.studies.bench import grid_scenario
from formflight.studies.reconfiguration import reconfiguration_scenario
from tests.io.scenario_equal import scenario_differences

BENCH_3 = """
schema_version = 1
name = "bench-3"
duration = 0.5
[simulation]
dt_physics = 0.001
dt_control = 0.005
dt_planner = 0.05
dt_log = 0.01
[[drones.list]]
initial_position = [0.0, 0.0, 5.0]
waypoints = [{ time = 0.2, position = [1.0, 1.0, 6.0] }]
[[drones.list]]
initial_position = [2.0, 0.0, 5.0]
waypoints = [{ time = 0.2, position = [3.0, 1.0, 6.0] }]
[[drones.list]]
initial_position = [0.0, 2.0, 5.0]
waypoints = [{ time = 0.2, position = [1.0, 3.0, 6.0] }]
"""

RECONFIGURATION = """
schema_version = 1
name = "swap"
duration = 1.25
seed = 3
[simulation]
plant = "nonlinear"
dt_planner = 0.05
dt_log = 0.02
[controller]
type = "lqr"
[[drones.list]]
id = "s0"
initial_position = [0.5, -1.0, 2.0]
[[drones.list]]
id = "s1"
initial_position = [1.5, 1.0, 2.5]
"""


def test_the_bench_grid_is_the_scenario_of_its_file() -> None:
    built = grid_scenario(3, 0.5)
    assert built.source == "<bench 3>"
    assert scenario_differences(parse_scenario(BENCH_3), built) == []
    assert [d.id for d in built.drones] == ["d0", "d1", "d2"]


def test_the_reconfiguration_swarm_is_the_scenario_of_its_file() -> None:
    positions = np.array([[0.5, -1.0, 2.0], [1.5, 1.0, 2.5]])
    # 1.23 s is rounded up to a whole planner period.
    built = reconfiguration_scenario(positions, 1.23, name="swap", dt_log=0.02, seed=3)
    assert built.source == "<swap>"
    assert scenario_differences(parse_scenario(RECONFIGURATION), built) == []
