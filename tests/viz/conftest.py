"""A small saved formation run with a wind gust and an engine failure, shared by the viz tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from formflight.io.results import save
from formflight.result import SimResult
from formflight.simulation import run
from tests.conftest import make_scenario

# Leader L, sub-leader S with follower F; F loses an engine at 1.5 s; a gust from 0.5 s.
FORMATION = """
[formation]
safe_distance = 0.8
max_speed = 1.0

[metrics]
collision_distance = 0.5

[[events]]
type = "wind"
start = 0.5
end = 1.0
shape = "gust"
force = [0.3, 0.0, 0.0]

[[events]]
type = "rotor_failure"
time = 1.5
drone = "F"
rotor = 1
"""
DRONES = """
[[drones.list]]
id = "L"
initial_position = [0.0, 0.0, 3.0]
waypoints = [{ time = 0.2, position = [1.0, 0.0, 3.0] }]

[[drones.list]]
id = "S"
parent = "L"
offset = [-1.0, 0.0, 0.0]
initial_position = [-1.0, 0.0, 3.0]

[[drones.list]]
id = "F"
parent = "S"
offset = [-1.0, 0.5, 0.0]
initial_position = [-2.0, 0.5, 3.0]
"""


@pytest.fixture(scope="session")
def formation_result() -> SimResult:
    """Three drones in a tree, 2.5 s, with a gust and an engine failure of the follower."""
    return run(make_scenario(DRONES, duration=2.5, on_divergence="crash", extra=FORMATION))


@pytest.fixture(scope="session")
def saved_result(formation_result: SimResult, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``formation_result`` as a result file."""
    return save(formation_result, tmp_path_factory.mktemp("run") / "result.nc")
