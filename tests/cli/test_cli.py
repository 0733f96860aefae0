"""The command line as a user runs it: output shapes, exit codes, bad input."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from formflight.io.scenario import parse_scenario
from tests.conftest import scenario_text
from tests.processes import formflight

DRONE = """
[[drones.list]]
id = "a"
initial_position = [0.0, 0.0, 5.0]
waypoints = [{ time = 0.2, position = [0.5, 0.0, 5.0] }]
"""


def ff(
    *args: str, cwd: Path | None = None, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    """Run ``formflight ARGS`` as a user does, in its own process group (``tests.processes``)."""
    return formflight(*args, cwd=cwd, env=env)


def test_scenarios_lists_builtins_one_line_each() -> None:
    res = ff("scenarios")
    assert res.returncode == 0
    lines = res.stdout.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == [
        "engine-failure",
        "hierarchical-formation",
        "leader-failure",
        "moving-platform-landing",
        "radio-failure",
        "step-response",
        "waypoints",
    ]


def test_show_prints_a_valid_scenario() -> None:
    res = ff("show", "step-response")
    assert res.returncode == 0
    assert parse_scenario(res.stdout).name == "step-response"


def test_run_json_is_one_object_with_the_documented_keys(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(DRONE, duration=1.0))
    res = ff("run", str(path), "--json", "--seed", "3", "--controller", "lqr")
    assert res.returncode == 0, res.stderr
    payload = json.loads(res.stdout)
    assert res.stdout.count("\n") == 1
    assert payload["scenario"] == "test" and payload["controller"] == "lqr"
    assert payload["seed"] == 3
    swarm = payload["metrics"]["swarm"]
    for key in ("settling_time_s", "max_final_error_m", "min_separation_m", "collisions"):
        assert key in swarm
    assert len(payload["metrics"]["drones"]) == 1


def test_run_out_writes_result_and_metrics(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(DRONE, duration=1.0))
    out = tmp_path / "out"
    res = ff("run", str(path), "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "result.nc"]
    from formflight.io.results import load

    assert load(out / "result.nc").scenario_name == "test"


def _bad(res: subprocess.CompletedProcess[str], *words: str) -> None:
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    for w in words:
        assert w in lines[0]


@pytest.mark.parametrize(
    ("text", "words"),
    [
        (scenario_text(DRONE) + "[oops\n", ["TOML syntax error"]),
        (scenario_text(DRONE, extra="[vehicle]\ncolour = 1\n"), ["vehicle.colour", "unknown key"]),
        (scenario_text(DRONE, extra='[vehicle]\nmass = "x"\n'), ["vehicle.mass", "number"]),
        (
            scenario_text(DRONE, extra="[vehicle]\nmass = -1.0\n"),
            ["vehicle.mass", "greater than 0"],
        ),
        (scenario_text(DRONE).replace("dt_physics = 0.001", "dt_physics = -1.0"), ["dt_physics"]),
        (scenario_text(DRONE, extra="[vehicle]\narm = nan\n"), ["vehicle.arm", "finite"]),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, text: str, words: list[str]) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    for cmd in ("validate", "run"):
        out = tmp_path / f"out-{cmd}"
        args = [cmd, str(path)] + (["--out", str(out)] if cmd == "run" else [])
        _bad(ff(*args), str(path), *words)
        assert not out.exists()


def test_missing_file(tmp_path: Path) -> None:
    _bad(ff("run", str(tmp_path / "missing.toml")), "missing.toml", "no such file")


def test_divergence_is_one_line_and_writes_nothing(tmp_path: Path) -> None:
    # Two engines of a plus quad fail: it flips over, and the scenario says stop.
    events = """
    [[events]]
    type = "rotor_failure"
    time = 0.1
    drone = "a"
    rotor = 1

    [[events]]
    type = "rotor_failure"
    time = 0.1
    drone = "a"
    rotor = 2
    """
    path = tmp_path / "flip.toml"
    path.write_text(scenario_text(DRONE, duration=3.0) + events)
    out = tmp_path / "out"
    _bad(ff("run", str(path), "--out", str(out)), "drone a diverged at t =", "runaway attitude")
    assert not out.exists()


def test_unknown_controller_and_scenario_names() -> None:
    _bad(ff("run", "step-response", "--controller", "nope"), "unknown controller 'nope'")
    _bad(ff("show", "nope"), "nope", "no such built-in scenario")


def test_bench_json_shape() -> None:
    res = ff("bench", "--json", "--sizes", "1,3", "--repeats", "1")
    assert res.returncode == 0, res.stderr
    payload = json.loads(res.stdout)
    assert [r["n_drones"] for r in payload["results"]] == [1, 3]
    for r in payload["results"]:
        assert r["drone_steps_per_s"] > 0 and r["dt_s"] == 0.001
    assert payload["compile_or_cache_load_s"] > 0


def test_bench_rejects_bad_sizes() -> None:
    _bad(ff("bench", "--sizes", "ten"), "--sizes")


def test_compare_json_has_one_result_per_case_and_controller() -> None:
    res = ff(
        "compare", "hierarchical-formation", "--controllers", "lqr",
        "--cases", "nominal,disturbance", "--json",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    payload = json.loads(res.stdout)
    assert [(r["case"], r["controller"]) for r in payload["results"]] == [
        ("nominal", "lqr"),
        ("disturbance", "lqr"),
    ]
    for r in payload["results"]:
        swarm = r["metrics"]["swarm"]
        assert swarm["collisions"] == 0 and swarm["settling_time_s"] > 0
    assert payload["thesis_smc_over_lqr_settling"] == 0.56


def test_compare_rejects_an_unknown_case() -> None:
    _bad(ff("compare", "hierarchical-formation", "--cases", "windy"), "no case 'windy'")


def test_an_unknown_option_is_click_s_usage_error_with_no_traceback() -> None:
    # Whichever copy of click typer raises from (its own, or click installed beside it).
    res = ff("run", "step-response", "--bogus")
    assert res.returncode == 2
    assert "No such option: --bogus" in res.stderr and "Traceback" not in res.stderr
