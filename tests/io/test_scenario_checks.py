"""Rules across keys are refused at load time, in one line naming the key, and by the
command line before anything is simulated."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from formflight.errors import ScenarioError
from formflight.io.checks import MAX_DRONE_STEPS
from formflight.io.scenario import builtin_text, parse_scenario
from tests.conftest import scenario_text

DRONE = """
[[drones.list]]
id = "a"
initial_position = [0.0, 0.0, 5.0]
waypoints = [{ time = 0.5, position = [1.0, 0.0, 5.0] }, { time = 1.5, position = [1.0, 1.0, 5.0] }]
"""
PAD_DRONES = """
[formation]

[deck]
position = [0.0, 0.0, 0.5]
size = [4.0, 2.0]

[[drones.list]]
id = "L"
initial_position = [0.0, 0.0, 3.0]
pad = [0.0, 0.0]

[[drones.list]]
id = "F"
parent = "L"
offset = [-1.0, 0.0, 0.0]
initial_position = [-1.0, 0.0, 3.0]
pad = [-1.0, 0.0]
"""


def _refused(text: str) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, "bad.toml")
    assert "\n" not in str(info.value) and str(info.value).startswith("bad.toml: ")
    return info.value


@pytest.mark.parametrize(
    ("text", "key", "words"),
    [
        (scenario_text(DRONE, extra="[metrics]\nstep_time = 24.0\n"), "metrics.step_time", "24"),
        (scenario_text(DRONE, extra="[metrics]\nstep_time = 2.0\n"), "metrics.step_time", "end"),
        (scenario_text(DRONE, duration=1.0), "drones.list[0].waypoints[1].time", "1.5"),
        (
            scenario_text(DRONE.replace("waypoints", "initial_yaw = 0.0\n#"), duration=1.0).replace(
                "[[drones.list]]",
                "[drones.defaults]\n"
                "waypoints = [{ time = 3.0, position = [0.0, 0.0, 5.0] }]\n\n[[drones.list]]",
            ),
            "drones.defaults.waypoints[0].time",
            "3",
        ),
        (
            scenario_text(DRONE)
            + '[[events]]\ntype = "rotor_failure"\ntime = 2.0\ndrone = "a"\nrotor = 1\n',
            "events[0].time",
            "end of the run",
        ),
        (
            scenario_text(DRONE)
            + '[[events]]\ntype = "wind"\nstart = 5.0\nend = 6.0\nforce = [1.0, 0.0, 0.0]\n',
            "events[0].start",
            "end of the run",
        ),
        (scenario_text(DRONE, duration=2.03), "duration", "multiple"),
        (
            scenario_text(DRONE).replace("dt_log = 0.01", "dt_log = 0.007"),
            "simulation.dt_log",
            "multiple",
        ),
        (
            scenario_text(DRONE).replace("dt_planner = 0.05", "dt_planner = 0.0501"),
            "simulation.dt_planner",
            "multiple",
        ),
        (
            scenario_text(DRONE, duration=1e12)
            .replace("dt_planner = 0.05", "dt_planner = 1e12")
            .replace("dt_log = 0.01", "dt_log = 1e12"),
            "simulation.dt_physics",
            "drone-steps",
        ),
        (scenario_text(DRONE, extra="[vehicle]\nmass = 2.0\n"), "vehicle", "hover"),
        (
            scenario_text(DRONE.replace("5.0]\nway", "-1.0]\nway")),
            "drones.list[0].initial_position",
            "below the ground",
        ),
        (
            scenario_text(PAD_DRONES.replace("[0.0, 0.0, 3.0]", "[0.0, 0.0, 0.2]")),
            "drones.list[0].initial_position",
            "inside the deck",
        ),
        (
            scenario_text(
                PAD_DRONES.replace(
                    "[0.0, 0.0, 0.5]",
                    "[0.0, 0.0, 0.5]\nheave = { amplitude = 0.6, frequency = 0.2 }",
                )
            ),
            "deck.heave.amplitude",
            "below the ground",
        ),
        (
            scenario_text(PAD_DRONES.replace("pad = [-1.0, 0.0]", "pad = [-3.0, 0.0]")),
            "drones.list[1].pad",
            "off the",
        ),
        (
            scenario_text(PAD_DRONES.replace('parent = "L"', 'parent = "F"')),
            "drones.list[1].parent",
            "own parent",
        ),
    ],
)
def test_a_rule_across_keys_is_one_line_naming_the_key(text: str, key: str, words: str) -> None:
    exc = _refused(text)
    assert exc.source == "bad.toml" and exc.key == key, str(exc)
    assert words in exc.message


@pytest.mark.parametrize(
    ("tiny", "key", "words"),
    [(5e-324, "simulation.dt_control", "multiple"), (1e-300, "simulation.dt_physics", "steps")],
)
def test_a_vanishing_physics_step_is_refused_not_an_overflow(
    tiny: float, key: str, words: str
) -> None:
    # Found by the fuzzing harness: dt_control / 5e-324 is infinite, and rounding it raised
    # OverflowError out of the loader. At 1e-300 the ratio is finite and whole: the run's
    # size is what is wrong.
    text = scenario_text(DRONE).replace("dt_physics = 0.001", f"dt_physics = {tiny!r}")
    exc = _refused(text)
    assert exc.key == key and words in exc.message


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("[0.0, 0.0, 5.0]\nway", "[1e300, 0.0, 5.0]\nway", "drones.list[0].initial_position[0]"),
        ("[1.0, 0.0, 5.0] }", "[1.0, -2e6, 5.0] }", "drones.list[0].waypoints[0].position[1]"),
    ],
)
def test_a_coordinate_beyond_a_thousand_km_is_refused(old: str, new: str, key: str) -> None:
    # Found by the fuzzing harness: a drone at x = 1e300 m passed the schema, and the
    # planner's neighbour search (scipy's cKDTree) overflowed into a traceback.
    exc = _refused(scenario_text(DRONE.replace(old, new)))
    assert exc.key == key and "1000000" in exc.message


def test_a_drone_that_is_its_own_parent_is_refused() -> None:
    text = builtin_text("hierarchical-formation").replace(
        'id = "F1"\nparent = "S1"', 'id = "F1"\nparent = "F1"'
    )
    assert 'parent = "F1"' in text
    exc = _refused(text)
    assert exc.key == "drones.list[4].parent" and "own parent" in exc.message


def test_a_parent_cycle_is_refused() -> None:
    text = builtin_text("hierarchical-formation")
    text = text.replace('id = "S1"\nparent = "L"', 'id = "S1"\nparent = "F1"')
    exc = _refused(text)
    assert exc.key == "drones.list" and ("cycle" in exc.message or "leader" in exc.message)


def test_a_rule_broken_only_in_a_case_names_the_case() -> None:
    text = scenario_text(DRONE) + "[cases.late.metrics]\nstep_time = 9.0\n"
    exc = _refused(text)
    assert str(exc).startswith("bad.toml: cases.late: metrics.step_time: ")


def test_the_limits_are_what_the_messages_say() -> None:
    # 10^12 drone-steps is the documented cap: one drone, 10^9 s at 1 ms is on it.
    assert MAX_DRONE_STEPS == 1e12


def _ff(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "formflight", *args], capture_output=True, text=True, timeout=120
    )


@pytest.mark.parametrize("command", ["validate", "run"])
def test_validate_and_run_refuse_a_late_step_time_before_simulating(
    command: str, tmp_path: Path
) -> None:
    path = tmp_path / "late.toml"
    # A long run: if it were simulated first, the command would take minutes.
    text = builtin_text("hierarchical-formation").replace("duration = 34.0", "duration = 3400.0")
    path.write_text(text.replace("step_time = 24.0", "step_time = 3424.0"))
    start = time.perf_counter()
    res = (
        _ff(command, str(path), "--out", str(tmp_path / "out"))
        if command == "run"
        else _ff(command, str(path))
    )
    assert time.perf_counter() - start < 60
    assert res.returncode == 2, res.stderr
    assert res.stderr.strip().splitlines() == [
        f"formflight: error: {path}: metrics.step_time: 3424 s is not before the end of "
        "the run (duration 3400 s)"
    ]
    assert not (tmp_path / "out").exists()


def test_logs_larger_than_memory_load_and_an_in_memory_run_refuses_them_in_one_line(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # 2e8 samples of one drone, about 38 GB of logs: a valid scenario for a streamed run
    # (tests/simulation/test_log_memory.py), refused by run() before any work.
    import formflight
    from formflight.io import checks

    monkeypatch.setattr(checks, "_physical_memory", lambda: 24 * 2.0**30)

    text = scenario_text(DRONE, duration=1e6).replace("dt_log = 0.01", "dt_log = 0.005")
    scenario = parse_scenario(text, "bad.toml")
    with pytest.raises(ScenarioError) as info:
        formflight.run(scenario)
    assert info.value.source == "bad.toml" and info.value.key == "simulation.dt_log"
    assert "GiB" in info.value.message and "\n" not in str(info.value)
