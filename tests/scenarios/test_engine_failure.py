"""The engine-failure and leader-failure scenarios: detection, reformation, no collision."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from formflight.errors import ScenarioError
from formflight.io import results
from formflight.io.scenario import builtin_text, load_scenario, parse_scenario
from formflight.metrics import summarize
from formflight.metrics.failure import FORMATION_ERROR_THRESHOLD
from formflight.planning.recovery import FAILURE_DETECTED, SLOT_MOVE, parse_move
from formflight.simulation import kernel as K
from formflight.simulation import run
from formflight.simulation.result import SimResult


def _detection_table() -> str:
    """The engine-failure scenario's own [failure_detection] table, as TOML."""
    spec = load_scenario("engine-failure").failure_detection
    assert spec is not None
    return "\n[failure_detection]\n" + "".join(
        f"{k} = {v!r}\n" for k, v in spec.model_dump().items()
    )


@pytest.mark.parametrize("controller", ["lqr", "smc"])
@pytest.mark.parametrize("case", ["nominal", "mismatch", "disturbance"])
def test_no_false_alarm_in_the_hierarchical_formation(case: str, controller: str) -> None:
    text = builtin_text("hierarchical-formation") + _detection_table()
    result = run(parse_scenario(text, "<test>", case), controller=controller)
    assert [e for e in result.events if e.kind in (FAILURE_DETECTED, SLOT_MOVE)] == []
    # Without an engine failure the metrics keep their fields.
    assert "detection_delay_s" not in summarize(result).to_dict()["swarm"]


@pytest.fixture(scope="module")
def flights() -> dict[tuple[str, str], SimResult]:
    return {
        (name, c): run(load_scenario(name), controller=c)
        for name in ("engine-failure", "leader-failure")
        for c in ("lqr", "smc")
    }


@pytest.mark.parametrize("controller", ["lqr", "smc"])
@pytest.mark.parametrize(("name", "drone"), [("engine-failure", "S1"), ("leader-failure", "L")])
def test_the_detector_fires_on_the_failed_drone(
    flights: dict[tuple[str, str], SimResult], name: str, drone: str, controller: str
) -> None:
    result = flights[name, controller]
    swarm = summarize(result).to_dict()["swarm"]
    assert swarm["failed_drone"] == drone
    assert swarm["false_alarms"] == 0
    latency = load_scenario(name).failure_detection.latency  # type: ignore[union-attr]
    # Never before the latency has passed, and within half a second of the failure.
    assert latency - 1e-9 <= swarm["detection_delay_s"] <= 0.5
    detected = [e for e in result.events if e.kind == FAILURE_DETECTED]
    assert [result.drone_ids[e.drone] for e in detected] == [drone]


@pytest.mark.parametrize("controller", ["lqr", "smc"])
@pytest.mark.parametrize(
    ("name", "expected_moves", "distance"),
    [
        ("engine-failure", [("F1", "S1")], np.sqrt(1.25)),
        ("leader-failure", [("S2", "L"), ("F3", "S2")], 2.0),
    ],
)
def test_the_scenario_reforms_without_a_collision(
    flights: dict[tuple[str, str], SimResult],
    name: str,
    expected_moves: list[tuple[str, str]],
    distance: float,
    controller: str,
) -> None:
    result = flights[name, controller]
    m = summarize(result)
    swarm = m.to_dict()["swarm"]
    assert swarm["collisions"] == 0
    assert swarm["collisions_healthy"] == 0
    assert swarm["collisions_with_failed"] == 0
    assert swarm["min_separation_m"] > swarm["collision_distance_m"]
    moves = [e for e in result.events if e.kind == SLOT_MOVE]
    ids = result.drone_ids
    assert [(ids[e.drone], ids[parse_move(e, ids).slot_to]) for e in moves] == expected_moves
    assert swarm["moves"] == {"count": len(expected_moves), "distance_m": pytest.approx(distance)}
    assert 0.0 < swarm["reformation_time_s"] < 10.0
    assert swarm["formation_error_after_m"] < FORMATION_ERROR_THRESHOLD
    # The failed drone fell to the ground: crashed there, with its impact speed.
    failed = ids.index(swarm["failed_drone"])
    assert result.status[failed] == K.CRASHED
    assert result.positions[-1, failed, 2] == pytest.approx(0.0, abs=1e-6)
    assert result.touchdown_speed[failed] > 1.0
    # Rule 4: after detection, at every planner tick no healthy setpoint is in the
    # cylinder of radius safe_distance below and around the failed drone.
    sc = load_scenario(name)
    safe = sc.formation.safe_distance  # type: ignore[union-attr]
    t_detect = next(e.time for e in result.events if e.kind == FAILURE_DETECTED)
    every = round(sc.simulation.dt_planner / sc.simulation.dt_log)
    ticks = np.flatnonzero(result.time >= t_detect - 1e-9)
    ticks = ticks[ticks % every == 0]
    healthy = [i for i in range(len(ids)) if i != failed]
    sp = result.position_setpoints[ticks][:, healthy]
    obstacle = result.positions[ticks, failed][:, None]
    radial = np.linalg.norm(sp[..., :2] - obstacle[..., :2], axis=-1)
    assert np.all((radial >= safe - 1e-9) | (sp[..., 2] >= obstacle[..., 2] + safe))
    # The drone now in the leader's slot ends on the mission's last waypoint.
    leader = ids.index(expected_moves[0][0]) if name == "leader-failure" else 0
    np.testing.assert_allclose(result.positions[-1, leader], [6.0, 3.0, 4.0], atol=0.05)


def test_the_failure_events_round_trip_through_a_result_file(
    flights: dict[tuple[str, str], SimResult], tmp_path
) -> None:
    result = flights["leader-failure", "lqr"]
    again = results.load(results.save(result, tmp_path / "r.nc"))
    assert again.events == result.events
    assert summarize(again).to_dict()["swarm"] == summarize(result).to_dict()["swarm"]


@pytest.mark.parametrize(
    ("line", "bad", "words"),
    [
        (
            "latency = 0.2 ",
            "latency = -0.1 ",
            ["failure_detection.latency", "greater than or equal"],
        ),
        ("tilt = 0.6 ", "tilt = 2.0 ", ["failure_detection.tilt", "less than"]),
        ("tilt = 0.6 ", "threshold = 1.0 ", ["failure_detection.threshold", "unknown key"]),
    ],
)
def test_a_bad_detection_table_is_one_line_and_exit_2(
    tmp_path: Path, line: str, bad: str, words: list[str]
) -> None:
    text = builtin_text("engine-failure")
    assert text.count(line) == 1
    text = text.replace(line, bad)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    done = subprocess.run(
        [sys.executable, "-m", "formflight", "validate", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr
    assert str(path) in lines[0] and all(w in lines[0] for w in words)


def test_detection_needs_a_formation() -> None:
    text = builtin_text("waypoints") + "\n[failure_detection]\nlatency = 0.1\n"
    with pytest.raises(ScenarioError, match="failure_detection: needs a \\[formation\\]"):
        parse_scenario(text, "<test>")


@pytest.mark.parametrize("case", ["mismatch", "disturbance"])
@pytest.mark.parametrize("name", ["engine-failure", "leader-failure"])
def test_the_failure_cases_reform_without_a_collision(name: str, case: str) -> None:
    swarm = summarize(run(load_scenario(name, case))).to_dict()["swarm"]
    assert swarm["false_alarms"] == 0
    assert swarm["collisions"] == 0
    assert 0.0 < swarm["reformation_time_s"] < 10.0
    assert swarm["formation_error_after_m"] < FORMATION_ERROR_THRESHOLD
