"""Metrics out of core (chunk by chunk, during the run and from the file) against summarize."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import formflight
from formflight.dynamics import layout as L
from formflight.errors import InvalidArgumentError
from formflight.io.scenario import builtin_names, load_scenario
from formflight.metrics import summarize
from formflight.metrics.step import step_metrics
from formflight.metrics.stream import (
    RunningMetrics,
    _StepSearch,
    file_chunks,
    flown_plants,
    summarize_file,
)
from formflight.result import LogChunk
from formflight.simulation.stream import stream_run

# Sums and means are taken in another order chunk by chunk (numpy sums a whole
# array pairwise): a few units in the last place. Everything else is exact.
RTOL = 1e-12


def _assert_same(expected, got, path="metrics"):
    if isinstance(expected, dict):
        assert expected.keys() == got.keys(), path
        for key in expected:
            _assert_same(expected[key], got[key], f"{path}.{key}")
    elif isinstance(expected, list):
        assert len(expected) == len(got), path
        for i, (a, b) in enumerate(zip(expected, got, strict=True)):
            _assert_same(a, b, f"{path}[{i}]")
    elif isinstance(expected, float) and isinstance(got, float):
        assert math.isclose(expected, got, rel_tol=RTOL, abs_tol=1e-13), (path, expected, got)
    else:
        assert expected == got, (path, expected, got)


def _cases():
    for name in builtin_names():
        for case in load_scenario(name).cases:
            yield name, case


@pytest.mark.parametrize(("name", "case"), list(_cases()))
def test_streamed_metrics_equal_summarize_on_every_builtin_case(tmp_path, name, case):
    scenario = load_scenario(name, case)
    expected = summarize(formflight.run(scenario)).to_dict()
    running = RunningMetrics(scenario)
    path = tmp_path / "r.nc"
    streamed = stream_run(scenario, path, chunk_samples=37, on_chunk=running.update)
    _assert_same(expected, running.finish(streamed.result, file_chunks(path, 53)).to_dict())
    _assert_same(expected, summarize_file(path, chunk_samples=64).to_dict())


def test_the_flown_plants_are_the_runs_with_mismatch():
    scenario = load_scenario("hierarchical-formation", "mismatch")
    assert flown_plants(scenario) == formflight.run(scenario).plant


def test_a_crossing_swarm_counts_the_collisions_summarize_counts(tmp_path):
    # Two lines of drones fly through each other: many contact episodes, above the
    # brute-force size, so both sides use the cell list and must agree exactly.
    from formflight.io.scenario import scenario_from_dict

    drones = []
    for i in range(80):
        y = 0.6 * (i // 2)
        x0, x1 = (0.0, 1.2) if i % 2 == 0 else (1.2, 0.0)
        drones.append(
            {
                "initial_position": [x0, y, 5.0],
                "waypoints": [{"time": 0.0, "position": [x1, y, 5.0]}],
            }
        )
    tables = {
        "schema_version": 1,
        "name": "crossing",
        "duration": 4.0,
        "simulation": {"on_divergence": "crash"},
        "drones": {"list": drones},
        "metrics": {"collision_distance": 0.5},
    }
    scenario = scenario_from_dict(tables, source="<test>")
    whole = formflight.run(scenario)
    expected = summarize(whole).to_dict()
    assert expected["swarm"]["collisions"] > 0
    path = formflight.save(whole, tmp_path / "whole.nc")
    _assert_same(expected, summarize_file(path, chunk_samples=17).to_dict())
    assert np.isfinite(expected["swarm"]["min_separation_m"])


def _logs(position, setpoint):
    """States and setpoints ``(T, N, 12)``, ``(T, N, 4)`` holding these positions and setpoints."""
    t_count, n = position.shape[:2]
    states = np.zeros((t_count, n, L.N_STATE))
    states[..., L.POS] = position
    setpoints = np.zeros((t_count, n, L.N_SETPOINT))
    setpoints[..., L.SP_X : L.SP_Z + 1] = setpoint
    return states, setpoints


def _one_pass_step(t, position, setpoint, band, step_time, chunk, reads):
    """``_StepSearch`` fed in chunks; ``reads`` gets each (start, stop) it asks for again."""
    states, setpoints = _logs(position, setpoint)
    search = _StepSearch(position.shape[1], t, step_time, band)
    for a in range(0, t.size, chunk):
        search.update(a, states[a : a + chunk], setpoints[a : a + chunk])

    def again(names, start=0, stop=None):
        reads.append((start, stop))
        stop = t.size if stop is None else stop
        for a in range(start, stop, 5):
            b = min(stop, a + 5)
            empty = np.empty((b - a, position.shape[1], 0))
            yield LogChunk(a, t[a:b], states[a:b], empty, empty, empty)

    return search.finish(again, t, band)


# Each drone's setpoint: held, stepped, repeated exactly, or crept by less than the
# tolerance; its position follows by a first-order lag that may overshoot.
moves = st.sampled_from([0.0, 0.0, 0.0, 1e-12, 0.3, 2.0])
series = st.builds(
    lambda seed, t_count, n, gains: (seed, t_count, n, gains),
    st.integers(0, 2**32 - 1),
    st.integers(2, 50),
    st.integers(1, 4),
    st.lists(st.floats(0.1, 1.8), min_size=4, max_size=4),
)


@settings(max_examples=150, deadline=None)
@given(
    series,
    st.lists(moves, min_size=50, max_size=50),
    st.sampled_from([0.02, 0.1]),
    st.none() | st.floats(0.0, 0.5),
    st.integers(1, 9),
)
def test_the_one_pass_step_response_equals_step_metrics_on_generated_series(
    case, sizes, band, step_time, chunk
):
    seed, t_count, n, gains = case
    rng = np.random.default_rng(seed)
    t = np.arange(t_count) * 0.01
    setpoint = np.empty((t_count, n, 3))
    setpoint[0] = rng.uniform(-1.0, 1.0, (n, 3))
    for j in range(1, t_count):
        which = rng.integers(0, n)
        setpoint[j] = setpoint[j - 1]
        setpoint[j, which] += sizes[j] * rng.normal(size=3)
    position = np.empty_like(setpoint)
    position[0] = setpoint[0] + rng.normal(0.0, 0.3, (n, 3)) * rng.integers(0, 2)
    velocity = np.zeros((n, 3))
    for j in range(1, t_count):
        velocity = 0.5 * velocity + np.array(gains[:n])[:, None] * (setpoint[j] - position[j - 1])
        position[j] = position[j - 1] + velocity
    if step_time is not None and step_time > t[-1] + 1e-9:
        with pytest.raises(InvalidArgumentError):
            _one_pass_step(t, position, setpoint, band, step_time, chunk, [])
        return
    want = step_metrics(t, position, setpoint, band, step_time=step_time)
    got = _one_pass_step(t, position, setpoint, band, step_time, chunk, [])
    # The same float operations in the same order: equal, NaN where NaN.
    for field in ("step_time_s", "settling_time_s", "settled_at_s", "rise_time_s", "overshoot_pct"):
        np.testing.assert_array_equal(getattr(got, field), getattr(want, field), err_msg=field)


def test_a_setpoint_that_creeps_after_the_fixed_step_reads_only_its_step_to_the_creep():
    # A 1 m step at sample 100 (the fixed step_time), then a 1 mm creep at sample 300:
    # the response is measured on the way against the crept setpoint from 300 on, and
    # samples 100 to 299 are read again to measure them against it too.
    t = np.arange(500) * 0.01
    setpoint = np.zeros((500, 1, 3))
    setpoint[100:, 0, 2] = 1.0
    setpoint[300:, 0, 2] = 1.001
    lag = 1.0 - np.exp(-np.maximum(t - 1.0, 0.0) / 0.3)
    position = np.zeros_like(setpoint)
    position[:, 0, 2] = np.where(t >= 1.0, lag * 1.001, 0.0)
    reads = []
    got = _one_pass_step(t, position, setpoint, 0.02, 1.0, 64, reads)
    want = step_metrics(t, position, setpoint, 0.02, step_time=1.0)
    assert reads == [(100, 300)]
    assert np.isfinite([want.settled_at_s, want.rise_time_s]).all()
    for field in ("settled_at_s", "rise_time_s", "overshoot_pct"):
        np.testing.assert_array_equal(getattr(got, field), getattr(want, field), err_msg=field)


def test_a_step_with_nothing_after_it_reads_nothing_again():
    t = np.arange(300) * 0.01
    setpoint = np.zeros((300, 2, 3))
    setpoint[50:, :, 0] = 2.0
    position = np.where(
        (t >= 0.5)[:, None, None], setpoint * (1 - np.exp(-(t - 0.5) / 0.2))[:, None, None], 0.0
    )
    reads = []
    got = _one_pass_step(t, position, setpoint, 0.02, None, 17, reads)
    assert reads == []
    want = step_metrics(t, position, setpoint, 0.02)
    np.testing.assert_array_equal(got.settled_at_s, want.settled_at_s)


def test_file_chunks_read_the_samples_and_variables_asked_for(tmp_path):
    scenario = load_scenario("step-response").replace(duration=1.5)
    result = formflight.run(scenario)
    path = formflight.save(result, tmp_path / "r.nc")
    chunks = list(file_chunks(path, 7)(("states",), start=5, stop=23))
    assert [c.first for c in chunks] == [5, 12, 19]
    np.testing.assert_array_equal(np.concatenate([c.states for c in chunks]), result.states[5:23])
    np.testing.assert_array_equal(np.concatenate([c.time for c in chunks]), result.time[5:23])
    assert all(c.setpoints.shape[-1] == 0 for c in chunks)
