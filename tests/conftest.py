"""Shared helpers for the tests."""

from __future__ import annotations

import copy
import textwrap
import tomllib
from typing import Any

import pytest
import tomli_w

from formflight.io.scenario import Scenario, scenario_from_dict

# The tests' rates: 1 ms physics, 5 ms control, 50 ms planner, 10 ms log.
RATES = {"dt_physics": 0.001, "dt_control": 0.005, "dt_planner": 0.05, "dt_log": 0.01}
Tables = dict[str, Any]


def scenario_tables(
    drones: list[Tables] | str,
    duration: float = 2.0,
    seed: int = 0,
    plant: str = "nonlinear",
    on_divergence: str = "error",
    extra: Tables | str | None = None,
) -> Tables:
    """A test scenario's tables: the tests' rates, ``drones`` as ``[[drones.list]]`` and
    ``extra`` tables laid over them (a table merges key by key, ``events`` add up).

    ``drones`` and ``extra`` are dicts, or TOML snippets (a drones snippet may hold
    other tables too).
    """
    tables: Tables = {
        "schema_version": 1,
        "name": "test",
        "duration": duration,
        "seed": seed,
        "simulation": {**RATES, "plant": plant, "on_divergence": on_divergence},
    }
    if isinstance(extra, str):
        extra = tomllib.loads(textwrap.dedent(extra))
    _lay_over(tables, copy.deepcopy(extra or {}))
    if isinstance(drones, str):
        _lay_over(tables, tomllib.loads(textwrap.dedent(drones)))
    else:
        tables["drones"] = {"list": copy.deepcopy(drones)}
    return tables


def _lay_over(base: Tables, top: Tables) -> None:
    for key, value in top.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            _lay_over(base[key], value)
        elif key == "events" and key in base:
            base[key] = [*base[key], *value]
        else:
            base[key] = value


# A test file's head, for tests whose point is the text of a file.
HEAD = """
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
    drones: list[Tables] | str,
    duration: float = 2.0,
    seed: int = 0,
    plant: str = "nonlinear",
    on_divergence: str = "error",
    extra: Tables | str | None = None,
) -> str:
    """The file of ``scenario_tables``, for tests of files and of the command line.

    Given TOML snippets, it is the test head with them as written (tests that
    edit or break the text rely on its lines); given dicts, the tables as
    TOML.
    """
    if isinstance(drones, str) and (extra is None or isinstance(extra, str)):
        head = HEAD.format(duration=duration, seed=seed, plant=plant, on_divergence=on_divergence)
        return head + textwrap.dedent(extra or "") + textwrap.dedent(drones)
    tables = scenario_tables(drones, duration, seed, plant, on_divergence, extra)
    return tomli_w.dumps(tables)


def make_scenario(drones: list[Tables] | str, source: str = "<test>", **kw: Any) -> Scenario:
    """The validated scenario of ``scenario_tables``; errors start with ``source``."""
    return scenario_from_dict(scenario_tables(drones, **kw), source=source)


def drone(
    id: str,
    start: tuple[float, float, float],
    *waypoints: tuple[float, tuple[float, float, float]],
    **keys: Any,
) -> Tables:
    """A ``[[drones.list]]`` table: its id, start, ``(time, position)`` waypoints, other keys."""
    table: Tables = {"id": id, "initial_position": list(start)}
    if waypoints:
        table["waypoints"] = [{"time": t, "position": list(p)} for t, p in waypoints]
    return {**table, **keys}


@pytest.fixture
def step_drone() -> Tables:
    """One drone hovering at (0, 0, 5) m that steps to (1, -1, 5.5) m at t = 0.5 s."""
    return drone("a", (0.0, 0.0, 5.0), (0.5, (1.0, -1.0, 5.5)))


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
