"""Failure metrics on hand-built results: every number known by construction.

The swarm is engine-failure's ten-drone tree (its scenario text rides in the
result, so the metrics find the slots there); the positions are written by hand:
the leader flies a straight line, every drone in the formation sits on its slot
relative to the leader, one mover carries a vertical error of our choosing, and
the failed drone is put where it meets its neighbours as we decide. The
definitions are those of docs/failures.md.
"""

from __future__ import annotations

import numpy as np
import pytest

from formflight.dynamics import layout as L
from formflight.dynamics.params import QuadParams
from formflight.io.scenario import load_scenario
from formflight.metrics.failure import failure_metrics
from formflight.result import Event, SimResult

DT = 0.01  # log period [s]
N_SAMPLES = 1001  # 0 to 10 s
COLLISION = 0.6  # m, centre distance of a contact
SCENARIO = load_scenario("engine-failure")
IDS = tuple(d.id for d in SCENARIO.drones)  # L, S1, S2, S3, F1, ..., F6

# Each slot relative to the leader's, by hand from engine-failure.toml's offsets
# (a follower's slot is its parent's plus its offset).
SLOT = {
    "L": (0.0, 0.0, 0.0),
    "S1": (-1.0, 1.5, 0.0),
    "S2": (-1.0, 0.0, 0.0),
    "S3": (-1.0, -1.5, 0.0),
    "F1": (-2.0, 2.0, 0.0),
    "F2": (-2.0, 1.0, 0.0),
    "F3": (-2.0, 0.0, 0.0),
    "F4": (-3.0, 0.0, 0.0),
    "F5": (-2.0, -1.0, 0.0),
    "F6": (-2.0, -2.0, 0.0),
}

T_FAIL = 2.0  # S1 loses an engine
T_DETECT = 2.3  # the planner declares it failed; F1 moves into S1's slot
K_DETECT = 230  # its log sample


def _leader_path() -> np.ndarray:
    """The leader's positions ``(T, 3)``: a straight climb-free line, so the slots move."""
    t = np.arange(N_SAMPLES) * DT
    return np.stack([0.3 * t, -0.1 * t, np.full_like(t, 3.0)], axis=1)


def _positions(slot_of: dict[str, str]) -> np.ndarray:
    """``(T, N, 3)``: every drone exactly on its slot ``slot_of[id]`` relative to the leader."""
    lead = _leader_path()
    return np.stack([lead + np.array(SLOT[slot_of[name]]) for name in IDS], axis=1)


def _result(positions: np.ndarray, events: list[Event]) -> SimResult:
    n_t, n = positions.shape[:2]
    states = np.zeros((n_t, n, L.N_STATE))
    states[..., L.POS] = positions
    zeros = np.zeros((n_t, n, 4))
    nan = np.full(n, np.nan)
    return SimResult(
        time=np.arange(n_t) * DT,
        states=states,
        setpoints=zeros,
        inputs=zeros,
        rotor_thrusts=zeros,
        drone_ids=IDS,
        plant=(QuadParams(),) * n,
        status=np.zeros(n, dtype=np.int64),
        touchdown_time=nan,
        touchdown_speed=nan,
        events=tuple(sorted(events, key=lambda e: e.time)),
        scenario_name=SCENARIO.name,
        scenario_text=SCENARIO.to_toml(),
        controller="lqr",
        seed=0,
        settling_band=0.02,
        version="test",
    )


def _s1_failure_events() -> list[Event]:
    return [
        Event(T_FAIL, "rotor_failure", IDS.index("S1"), "rotor 1 of S1"),
        Event(T_DETECT, "failure_detected", IDS.index("S1"), "S1: by hand"),
        Event(T_DETECT, "slot_move", IDS.index("F1"), "slot F1 -> S1, 1.118034 m"),
    ]


def _s1_failure(mover_error: np.ndarray, failed_height: np.ndarray) -> SimResult:
    """S1 fails; F1 flies S1's slot plus ``mover_error`` [m] straight up; S1 itself hovers
    ``failed_height`` [m] straight above F2."""
    slot_of = {name: name for name in IDS}
    slot_of["F1"] = "S1"
    slot_of["S1"] = "F2"
    pos = _positions(slot_of)
    pos[:, IDS.index("F1"), 2] += mover_error
    pos[:, IDS.index("S1"), 2] += failed_height
    return _result(pos, _s1_failure_events())


def _error_profile() -> np.ndarray:
    """F1's error from its new slot, by sample: out of formation until 3 s, a 0.5 s dip
    into it (3.0-3.5 s), out again, then within it from 5 s to the end (10 s)."""
    e = np.full(N_SAMPLES, 0.5)
    e[300:350] = 0.05
    e[350:500] = 0.3
    e[500:] = 0.02
    return e


def _far_above() -> np.ndarray:
    return np.full(N_SAMPLES, 5.0)  # 5 m above F2: near nobody


@pytest.mark.parametrize(
    ("hold", "reformed_at"),
    [
        (0.4, 3.0),  # the 0.5 s dip is long enough
        (1.0, 5.0),  # the documented hold: only the last stretch lasts 1 s
        (6.0, 5.0),  # longer than what is left (5 s): the stretch to the end counts
    ],
)
def test_the_reformation_waits_for_the_hold(hold: float, reformed_at: float) -> None:
    result = _s1_failure(_error_profile(), _far_above())
    m = failure_metrics(result, COLLISION, threshold=0.1, hold=hold)
    assert m.reformation_time_s == pytest.approx(reformed_at - T_DETECT, abs=1e-9)
    assert m.formation_error_after_m == pytest.approx(0.02, abs=1e-12)
    assert m.detection_delay_s == pytest.approx(T_DETECT - T_FAIL, abs=1e-9)
    assert m.failed_drone == "S1"
    assert m.false_alarms == 0


def test_the_reformation_counts_only_from_the_detection() -> None:
    # In formation from the start, out of it for 0.2 s after the detection, then in
    # for good: reformed 0.2 s after the detection, not at t = 0.
    e = np.full(N_SAMPLES, 0.02)
    e[K_DETECT : K_DETECT + 20] = 0.5
    m = failure_metrics(_s1_failure(e, _far_above()), COLLISION, threshold=0.1, hold=1.0)
    assert m.reformation_time_s == pytest.approx(0.2, abs=1e-9)


def test_a_formation_that_never_holds_is_never_reformed() -> None:
    e = np.where(np.arange(N_SAMPLES) % 50 < 25, 0.02, 0.5)  # 0.25 s in, 0.25 s out
    e[-1] = 0.5  # and out at the end
    m = failure_metrics(_s1_failure(e, _far_above()), COLLISION, threshold=0.1, hold=1.0)
    assert np.isnan(m.reformation_time_s)


def _failed_height_with_contacts() -> np.ndarray:
    """S1's height above F2, by sample: touching (< 0.6 m) during 0-0.09 s, 4.0-4.49 s
    and 6.0-6.19 s (three contact episodes, 80 samples), least 0.25 m at 6.0-6.19 s."""
    h = np.full(N_SAMPLES, 2.0)
    h[0:10] = 0.5
    h[400:450] = 0.4
    h[600:620] = 0.25
    return h


def test_collisions_with_the_failed_drone_are_episodes_not_samples() -> None:
    result = _s1_failure(np.zeros(N_SAMPLES), _failed_height_with_contacts())
    m = failure_metrics(result, COLLISION)
    assert m.collisions_with_failed == 3  # three entries into contact, 80 samples in it
    # Its least distance to a healthy drone: 0.25 m above F2. Its next nearest is F3,
    # 1 m away horizontally (F2's slot to F3's), never nearer.
    assert m.min_separation_to_failed_m == pytest.approx(0.25, abs=1e-12)
    # The healthy drones sit on their slots: least 1 m apart (S2-F3, F3-F4, L-S2, ...),
    # and F1 in S1's slot is farther from each of them, so none touch.
    assert m.min_separation_healthy_m == pytest.approx(1.0, abs=1e-12)
    assert m.collisions_healthy == 0


def test_two_healthy_drones_touching_the_failed_one_are_two_episodes() -> None:
    # S1 sits at the midpoint of F2 and F3 (0.5 m from each, 1 m apart) for 0.3 s.
    slot_of = {name: name for name in IDS}
    slot_of["F1"] = "S1"
    slot_of["S1"] = "F1"  # on F1's vacated slot, 1 m or more from every drone
    pos = _positions(slot_of)
    mid = 0.5 * (pos[:, IDS.index("F2")] + pos[:, IDS.index("F3")])
    pos[100:130, IDS.index("S1")] = mid[100:130]
    m = failure_metrics(_result(pos, _s1_failure_events()), COLLISION)
    assert m.collisions_with_failed == 2
    assert m.min_separation_to_failed_m == pytest.approx(0.5, abs=1e-12)


def test_the_moves_are_counted_and_their_distances_summed() -> None:
    # S1 fails (F1 takes its slot, sqrt(1.25) m), later F1 fails too and F2 takes the
    # slot (F2's offset from S1's slot is (-1, -0.5): sqrt(1.25) m again). Two moves,
    # 2 sqrt(1.25) m; the distances written in the events are summed as written.
    slot_of = {name: name for name in IDS}
    slot_of["F2"] = "S1"
    for name in ("S1", "F1"):
        slot_of[name] = name
    pos = _positions(slot_of)
    pos[:, IDS.index("S1")] = (50.0, 50.0, 0.0)  # both fell far away
    pos[:, IDS.index("F1")] = (60.0, 50.0, 0.0)
    events = [
        *_s1_failure_events(),
        Event(5.0, "rotor_failure", IDS.index("F1"), "rotor 2 of F1"),
        Event(5.3, "failure_detected", IDS.index("F1"), "F1: by hand"),
        Event(5.3, "slot_move", IDS.index("F2"), "slot F2 -> S1, 1.118034 m"),
    ]
    m = failure_metrics(_result(pos, events), COLLISION)
    assert m.moves == {"count": 2, "distance_m": pytest.approx(2 * 1.118034, abs=1e-12)}
    assert m.failed_drone == "S1"  # the first failure is the one reported
    assert m.formation_error_after_m == pytest.approx(0.0, abs=1e-12)  # F2 on S1's slot


def test_a_swarm_whose_every_drone_is_declared_out_has_no_formation_to_measure() -> None:
    # Over bad enough links every healthy drone can be declared silent (and S1 never found):
    # no drone is left in the formation, so there is no formation error and no reformation.
    pos = _positions({name: name for name in IDS})
    events = [Event(T_FAIL, "rotor_failure", IDS.index("S1"), "rotor 1 of S1")] + [
        Event(T_DETECT, "radio_lost", IDS.index(name), f"{name}: by hand")
        for name in IDS
        if name != "S1"
    ]
    m = failure_metrics(_result(pos, events), COLLISION)
    assert np.isnan(m.formation_error_after_m) and np.isnan(m.reformation_time_s)
    assert m.false_alarms == len(IDS) - 1 and np.isnan(m.detection_delay_s)


def test_the_failing_drone_declared_before_its_fault_is_a_false_alarm() -> None:
    # A short range can silence S1 before its engine fails: that notice saw nothing of
    # the fault. It counts as a false alarm, and the delay is negative.
    pos = _positions({name: name for name in IDS})
    s1 = IDS.index("S1")
    events = [
        Event(T_FAIL - 1.0, "radio_lost", s1, "S1: by hand"),
        Event(T_FAIL, "rotor_failure", s1, "rotor 1 of S1"),
    ]
    m = failure_metrics(_result(pos, events), COLLISION)
    assert m.false_alarms == 1 and m.detection_delay_s == pytest.approx(-1.0, abs=1e-9)


def test_a_swarm_with_no_healthy_drone_has_no_distance_to_the_failed_one() -> None:
    # One drone, and it fails: no healthy drone to measure from, so no least distance
    # (inf), and no collision with it.
    from formflight.metrics import summarize
    from formflight.simulation.run import run
    from tests.conftest import drone, make_scenario

    fault = {"events": [{"type": "rotor_failure", "time": 1.0, "drone": "d0", "rotor": 1}]}
    scenario = make_scenario(
        [drone("d0", (0.0, 0.0, 5.0))], duration=3.0, on_divergence="crash", extra=fault
    )
    failure = summarize(run(scenario)).failure
    assert failure is not None
    assert failure.min_separation_to_failed_m == np.inf
    assert failure.collisions_with_failed == 0 and failure.collisions_healthy == 0
