"""The compiled loop carries nothing from drone to drone, and its threads fly the serial bits.

A drone after one whose rotors failed, that fell or that crashed, or that took
off from the ground, must fly exactly as it flies alone; and the parallel loop
(``prange`` over drones) must give the serial loop's every bit. A work array
shared between drones (rotor health, mixer, deck state ...) or a write to
another drone's rows would fail it.
"""

from __future__ import annotations

import numpy as np
import pytest

from formflight.result import CRASHED, FLYING
from formflight.simulation import kernel as K
from formflight.simulation import run
from tests.conftest import Tables, drone, make_scenario

N = 240  # enough drone-steps per call for the parallel loop, several drones per thread
DURATION = 2.0  # long enough for the drone that falls from 5 m to hit the ground
# Drone index: the rotors that fail, and when [s]. 5 falls level, 6 flips and
# its motors are cut, 40 spins down; 7, 8 and 41 follow them.
FAILURES = {5: ((1, 2, 3, 4), 0.3), 6: ((1, 2), 0.2), 40: ((1,), 0.25)}
ON_THE_GROUND = 8  # starts at rest on the ground and takes off
HEAVY = 41  # a plant of its own


def _table(i: int) -> Tables:
    x, y = 2.0 * (i % 16), 2.0 * (i // 16)
    keys: Tables = {"plant": {"mass": 1.1}} if i == HEAVY else {}
    if i == ON_THE_GROUND:  # a step small enough that LQR-I lifts it off without flipping
        return drone(f"d{i}", (x, y, 0.0), (0.2, (x, y, 1.0)), **keys)
    return drone(f"d{i}", (x, y, 5.0), (0.2, (x + 1.0, y - 1.0, 5.5)), **keys)


def _events(indices: list[int]) -> list[Tables]:
    return [
        {"type": "rotor_failure", "time": time, "drone": f"d{i}", "rotor": r}
        for i in indices
        if i in FAILURES
        for r, time in ((r, FAILURES[i][1]) for r in FAILURES[i][0])
    ]


def _fly(indices: list[int]):  # type: ignore[no-untyped-def]
    scenario = make_scenario(
        [_table(i) for i in indices],
        duration=DURATION,
        on_divergence="crash",
        extra={"events": _events(indices)},
    )
    return run(scenario)


LOGS = ("states", "setpoints", "inputs", "rotor_thrusts")


@pytest.fixture(scope="module")
def batch():  # type: ignore[no-untyped-def]
    # The parallel loop: one call's work (drones x steps) above its threshold.
    assert N * 10 * 5 >= K.PARALLEL_MIN_WORK
    return _fly(list(range(N)))


def test_the_failures_happen_as_the_test_means(batch) -> None:  # type: ignore[no-untyped-def]
    assert batch.status[5] == CRASHED and batch.status[6] == CRASHED
    assert batch.status[40] == CRASHED
    assert batch.status[7] == FLYING and batch.status[ON_THE_GROUND] == FLYING
    assert batch.positions[-1, ON_THE_GROUND, 2] > 0.5  # it took off
    assert "motor_cut" in {e.kind for e in batch.events if e.drone == 6}


def test_the_parallel_loop_flies_the_serial_loops_bits(
    batch, monkeypatch: pytest.MonkeyPatch
) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setattr(K, "PARALLEL_MIN_WORK", 10**15)
    serial = _fly(list(range(N)))
    for name in (*LOGS, "status", "touchdown_time", "touchdown_speed"):
        np.testing.assert_array_equal(getattr(serial, name), getattr(batch, name), err_msg=name)


@pytest.mark.parametrize("i", [5, 6, 7, ON_THE_GROUND, 40, HEAVY, N - 1])
def test_a_drone_in_the_swarm_flies_as_it_flies_alone(batch, i: int) -> None:  # type: ignore[no-untyped-def]
    alone = _fly([i])
    for name in LOGS:
        np.testing.assert_array_equal(getattr(alone, name)[:, 0], getattr(batch, name)[:, i], name)
    assert alone.status[0] == batch.status[i]
    np.testing.assert_array_equal(alone.touchdown_speed[0], batch.touchdown_speed[i])
