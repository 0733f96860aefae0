"""The engine-failure and leader-failure scenarios: detection, reformation, no collision."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from formflight.dynamics import layout as L
from formflight.dynamics.model import state_derivative
from formflight.dynamics.params import QuadParams
from formflight.errors import ScenarioError
from formflight.io import results
from formflight.io.scenario import (
    Scenario,
    builtin_text,
    load_scenario,
    parse_scenario,
    scenario_from_dict,
)
from formflight.metrics import summarize
from formflight.metrics.failure import FORMATION_ERROR_THRESHOLD, failure_metrics
from formflight.planning.recovery import FAILURE_DETECTED, SLOT_MOVE, parse_move
from formflight.result import CRASHED, SimResult
from formflight.simulation import run


def _with_detection(name: str) -> dict[str, Any]:
    """A built-in's tables with the engine-failure scenario's own [failure_detection] table."""
    spec = load_scenario("engine-failure").failure_detection
    assert spec is not None
    return {**tomllib.loads(builtin_text(name)), "failure_detection": spec.model_dump()}


# The reformation rule of docs/failures.md: the formation counts as reformed once its
# error stays at or below 0.1 m for 1 s (or to the end of the run).
DOC_THRESHOLD = 0.1
DOC_HOLD = 1.0


def _planner_ticks(result: SimResult, scenario: Scenario) -> np.ndarray:
    """Log rows at the planner ticks: each holds the state the drones broadcast then.

    The kernel logs the state before each control step, so the row of a tick is the
    state the planner was handed; the last row (logged after the last step) is no tick.
    """
    every = round(scenario.simulation.dt_planner / scenario.simulation.dt_log)
    return np.arange(0, result.time.size - 1, every)


def _expected_detection_time(result: SimResult, scenario: Scenario, drone: int) -> float:
    """When the rule of docs/failures.md declares ``drone`` failed, from the log alone.

    At each planner tick the drone is anomalous when its tilt (scipy's rotation: the
    angle of body z from the vertical) exceeds ``tilt``, or it is more than
    ``altitude_drop`` below the setpoint it was given at the previous tick while the
    model's world z-rate (eq. 5, ``state_derivative``) sinks faster than
    ``descent_speed``. Declared at the first tick at which it has been anomalous
    without a break for ``latency`` (ticks are 0.05 s apart: a hair under counts).
    """
    spec = scenario.failure_detection
    assert spec is not None
    rows = _planner_ticks(result, scenario)
    x = result.states[rows, drone]
    setpoint_z = result.setpoints[rows - (rows[1] - rows[0]), drone, L.SP_Z]
    tilt = np.arccos(Rotation.from_euler("ZYX", x[:, [L.PSI, L.THETA, L.PHI]]).as_matrix()[:, 2, 2])
    p = QuadParams()
    hover = np.tile([p.mass * p.g, 0.0, 0.0, 0.0], (rows.size, 1))
    sinking = -state_derivative(p, x, hover)[:, L.Z]
    bad = (tilt > spec.tilt) | (
        (setpoint_z - x[:, L.Z] > spec.altitude_drop) & (sinking > spec.descent_speed)
    )
    bad[0] = False  # the first tick has no earlier setpoint: the detector starts at the second
    start = None
    for k, row in enumerate(rows):
        t = result.time[row]
        if not bad[k]:
            start = None
            continue
        start = t if start is None else start
        if t - start >= spec.latency - 1e-9:
            return float(t)
    return float("nan")


def _slot_positions(scenario: Scenario) -> dict[str, np.ndarray]:
    """Each slot relative to the root slot: the offsets summed up the parent chain."""
    by_id = {d.id: d for d in scenario.drones}

    def rel(name: str) -> np.ndarray:
        d = by_id[name]
        if d.parent is None:
            return np.zeros(3)
        assert d.offset is not None
        return rel(d.parent) + np.asarray(d.offset)

    return {name: rel(name) for name in by_id}


def _expected_formation_error(result: SimResult, scenario: Scenario) -> np.ndarray:
    """``max_i |(p_i - p_leader) - (s_i - s_leader)|`` over the drones that keep a slot.

    The slots come from the scenario's offsets, the moves from the ``slot_move``
    events' text ("slot F1 -> S1, 1.118034 m": the drone takes the slot of S1).
    """
    ids = result.drone_ids
    slot = {name: name for name in ids}
    for e in result.events:
        if e.kind == SLOT_MOVE:
            slot[ids[e.drone]] = e.detail.split(" -> ")[1].split(",")[0]
    failed = {ids[e.drone] for e in result.events if e.kind in ("rotor_failure", FAILURE_DETECTED)}
    rel = _slot_positions(scenario)
    root = next(d.id for d in scenario.drones if d.parent is None)
    members = [name for name in ids if name not in failed]
    (leader,) = [name for name in members if slot[name] == root]
    pos = result.positions
    lead = pos[:, ids.index(leader)]
    return np.max(
        [
            np.linalg.norm(pos[:, ids.index(name)] - lead - rel[slot[name]], axis=1)
            for name in members
        ],
        axis=0,
    )


def _expected_reformation_time(
    result: SimResult, scenario: Scenario, hold: float = DOC_HOLD
) -> float:
    """From the detection to the first log sample from which the error stays at or under
    the threshold for ``hold`` (each sample standing for its dt_log) or to the end."""
    t_detect = next(e.time for e in result.events if e.kind == FAILURE_DETECTED)
    ok = _expected_formation_error(result, scenario) <= DOC_THRESHOLD
    span = round(hold / scenario.simulation.dt_log)
    for k in np.flatnonzero(result.time >= t_detect - 1e-9):
        if ok[k : k + span].all():
            return float(result.time[k] - t_detect)
    return float("nan")


@pytest.mark.parametrize("controller", ["lqr", "smc"])
@pytest.mark.parametrize("case", ["nominal", "mismatch", "disturbance"])
def test_no_false_alarm_in_the_hierarchical_formation(case: str, controller: str) -> None:
    tables = _with_detection("hierarchical-formation")
    result = run(scenario_from_dict(tables, case, "<test>"), controller=controller)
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
    detected = [e for e in result.events if e.kind == FAILURE_DETECTED]
    assert [result.drone_ids[e.drone] for e in detected] == [drone]
    # The tick the rule determines from the logged states (first anomalous tick plus
    # the latency), to the planner tick: not a window.
    sc = load_scenario(name)
    expected = _expected_detection_time(result, sc, result.drone_ids.index(drone))
    failed_at = next(e.time for e in result.events if e.kind == "rotor_failure")
    assert detected[0].time == pytest.approx(expected, abs=1e-9)
    assert swarm["detection_delay_s"] == pytest.approx(expected - failed_at, abs=1e-9)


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
    sc = load_scenario(name)
    # The reformation rule applied to the logged positions, to the log sample.
    assert swarm["reformation_time_s"] == pytest.approx(
        _expected_reformation_time(result, sc), abs=1e-9
    )
    assert swarm["formation_error_after_m"] == pytest.approx(
        _expected_formation_error(result, sc)[-1], abs=1e-12
    )
    assert swarm["formation_error_after_m"] < FORMATION_ERROR_THRESHOLD
    # The failed drone fell to the ground: crashed there, with its impact speed.
    failed = ids.index(swarm["failed_drone"])
    assert result.status[failed] == CRASHED
    assert result.positions[-1, failed, 2] == pytest.approx(0.0, abs=1e-6)
    assert result.touchdown_speed[failed] > 1.0
    # Rule 4: after detection, at every planner tick no healthy setpoint is in the
    # cylinder of radius safe_distance below and around the failed drone.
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
    sc = load_scenario(name, case)
    result = run(sc)
    swarm = summarize(result).to_dict()["swarm"]
    assert swarm["false_alarms"] == 0
    assert swarm["collisions"] == 0
    # Detection and reformation as the rules determine them from this run's log.
    failed = result.drone_ids.index(swarm["failed_drone"])
    failed_at = next(e.time for e in result.events if e.kind == "rotor_failure")
    expected = _expected_detection_time(result, sc, failed)
    assert swarm["detection_delay_s"] == pytest.approx(expected - failed_at, abs=1e-9)
    assert swarm["reformation_time_s"] == pytest.approx(
        _expected_reformation_time(result, sc), abs=1e-9
    )
    assert swarm["formation_error_after_m"] < FORMATION_ERROR_THRESHOLD


def test_the_hold_decides_the_reformation_time(
    flights: dict[tuple[str, str], SimResult],
) -> None:
    # In engine-failure the leader holds still until its last step at metrics.step_time
    # (22 s), which throws the tight tree out of formation again. A hold that cannot fit
    # between the detection and that step must move the reformation past the step; a
    # 1 s hold fits before it. Each value is the rule applied to the log.
    result = flights["engine-failure", "lqr"]
    sc = load_scenario("engine-failure")
    assert sc.metrics.step_time is not None
    t_detect = next(e.time for e in result.events if e.kind == FAILURE_DETECTED)
    before_step = sc.metrics.step_time - t_detect
    short = _expected_reformation_time(result, sc, hold=DOC_HOLD)
    long = _expected_reformation_time(result, sc, hold=before_step)
    assert short < before_step < long  # the scenario makes the hold matter
    distance = summarize(result).to_dict()["swarm"]["collision_distance_m"]
    for hold, expected in [(DOC_HOLD, short), (before_step, long)]:
        got = failure_metrics(result, distance, threshold=DOC_THRESHOLD, hold=hold)
        assert got.reformation_time_s == pytest.approx(expected, abs=1e-9), hold
