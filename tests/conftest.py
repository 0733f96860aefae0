"""Shared helpers for the tests."""

from __future__ import annotations

import textwrap

import pytest

from formflight.io.scenario import Scenario, parse_scenario

HOVER = """
schema_version = 1
name = "test"
duration = {duration}
seed = {seed}

[simulation]
dt_physics = 0.001
dt_control = 0.005
dt_planner = 0.05
dt_log = 0.01
plant = "{plant}"
on_divergence = "{on_divergence}"
"""


def scenario_text(
    drones: str,
    duration: float = 2.0,
    seed: int = 0,
    plant: str = "nonlinear",
    on_divergence: str = "error",
    extra: str = "",
) -> str:
    """A scenario file's text with the given ``[[drones.list]]`` tables and extra tables."""
    head = HOVER.format(duration=duration, seed=seed, plant=plant, on_divergence=on_divergence)
    return head + textwrap.dedent(extra) + textwrap.dedent(drones)


def make_scenario(drones: str, **kw: object) -> Scenario:
    """A validated scenario (see ``scenario_text``)."""
    return parse_scenario(scenario_text(drones, **kw), "<test>")  # type: ignore[arg-type]


@pytest.fixture
def step_drone() -> str:
    """One drone hovering at (0, 0, 5) m that steps to (1, -1, 5.5) m at t = 0.5 s."""
    return """
    [[drones.list]]
    id = "a"
    initial_position = [0.0, 0.0, 5.0]
    waypoints = [{ time = 0.5, position = [1.0, -1.0, 5.5] }]
    """


@pytest.fixture(scope="session", autouse=True)
def compiled() -> None:
    """Compile (or load) the kernels once, before any test's timeout runs: after an edit
    the package's keyed cache is cold, and a first compile on a busy two-core machine can
    take minutes, which a subprocess test's wait or the fuzzing harness's alarm would read
    as a hang. Later processes load what this one writes."""
    import numpy as np

    from formflight import run
    from formflight.io.scenario import load_scenario
    from formflight.planning.assignment import assign

    linear = load_scenario("moving-platform-landing")  # the linear plant
    run(linear.replace(duration=1.0, landing=None, failure_detection=None))
    run(load_scenario("step-response").replace(duration=1.5))  # past its step at 1 s
    rng = np.random.default_rng(0)
    for method in ("distance", "time", "capt", "tps"):
        assign(rng.normal(size=(8, 3)), rng.normal(size=(8, 3)), method)
