"""The consensus planner of docs/planners.md, flown, against the closed form of linear consensus.

The planner is the code on that page (its first Python block), so the page's
example is what these tests fly. Each drone's update reads only its own
setpoint and the setpoints its ring neighbours broadcast (``Inbox.messages``),
so the swarm's setpoints follow ``p_{k+1} = p_k - eps L (p_k - c)`` exactly;
the drones track them through their own closed loops, which the position
checks allow for by the loop's ramp lag, measured here on one drone.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import formflight
from formflight.errors import InvalidArgumentError
from formflight.planning.base import Inbox, Links, PlannerBase
from formflight.result import SimResult
from tests.conftest import drone, make_scenario

PAGE = Path(__file__).resolve().parents[2] / "docs" / "planners.md"
N = 6
GAIN, DT = 0.3, 0.05  # 1/s, s: eps = 0.015, the slow mode's time constant about 3.3 s
EPS = GAIN * DT
DURATION = 20.0
# The rate window starts after the faster modes have faded (see the rate test).
WINDOW_START = 8.0


def page_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", PAGE.read_text(encoding="utf-8"), re.S)


def consensus_planner_class() -> type:
    namespace: dict[str, object] = {}
    exec(page_blocks()[0], namespace)  # noqa: S102 - our own docs page
    return namespace["ConsensusPlanner"]  # type: ignore[return-value]


def ring_laplacian(n: int) -> np.ndarray:
    """Written out, not from ``Links.laplacian``: degree 2, -1 to each ring neighbour."""
    eye = np.eye(n)
    return 2.0 * eye - np.roll(eye, 1, axis=1) - np.roll(eye, -1, axis=1)


SLOTS = np.column_stack(
    [
        1.5 * np.cos(2 * np.pi * np.arange(N) / N),
        1.5 * np.sin(2 * np.pi * np.arange(N) / N),
        np.zeros(N),
    ]
)
START = (
    SLOTS + np.random.default_rng(3).uniform(-1.0, 1.0, (N, 3)) * [1.0, 1.0, 0.5] + [0.0, 0.0, 5.0]
)


def closed_form(
    laplacian: np.ndarray, start: np.ndarray, slots: np.ndarray, ticks: int, eps: float = EPS
) -> np.ndarray:
    """Setpoints ``(ticks, N, 3)`` in force from tick k: ``c + (I - eps L)^(k+1) (x(0) - c)``."""
    step = np.eye(len(start)) - eps * laplacian
    return np.array(
        [slots + np.linalg.matrix_power(step, k + 1) @ (start - slots) for k in range(ticks)]
    )


def at_ticks(result: SimResult, values: np.ndarray) -> np.ndarray:
    """The logged samples at the planner ticks."""
    per_tick = round(DT / (result.time[1] - result.time[0]))
    return values[:-1:per_tick]


def disagreement(offset_corrected: np.ndarray) -> np.ndarray:
    """Formation error ``(T,)`` [m]: distance of ``(T, N, 3)`` from its drone average."""
    spread = offset_corrected - offset_corrected.mean(axis=1, keepdims=True)
    return np.linalg.norm(spread, axis=(1, 2))


@pytest.fixture(scope="module")
def flight() -> SimResult:
    drones = [drone(f"d{i}", tuple(float(v) for v in p)) for i, p in enumerate(START)]
    scenario = make_scenario(drones, duration=DURATION)
    links = Links.undirected([(i, (i + 1) % N) for i in range(N)])
    planner = consensus_planner_class()(links, SLOTS, gain=GAIN, dt=DT)
    return formflight.run(scenario, planner=planner)


class Ramp(PlannerBase):
    """One drone's setpoint moving at RAMP_SPEED along every axis from its hover."""

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        return np.array([[*(HOVER + RAMP_SPEED * inbox.time), 0.0]])


HOVER, RAMP_SPEED, RAMP_TIME = np.array([0.0, 0.0, 5.0]), 0.2, 10.0


@pytest.fixture(scope="module")
def lag() -> tuple[float, float]:
    """The loop's ramp lag ``(xy, z)`` [s]: how far one drone of the same plant and
    controller trails a setpoint moving at constant speed, over the last 2 s of a ramp."""
    one = make_scenario([drone("a", tuple(HOVER))], duration=RAMP_TIME)
    result = formflight.run(one, planner=Ramp())
    tail = result.time > RAMP_TIME - 2.0
    behind = HOVER + RAMP_SPEED * result.time[tail, None] - result.positions[tail, 0]
    lag_x, lag_y, lag_z = behind.mean(axis=0) / RAMP_SPEED
    return (lag_x + lag_y) / 2, lag_z


def test_setpoints_are_the_closed_form_of_linear_consensus(flight: SimResult) -> None:
    setpoints = at_ticks(flight, flight.position_setpoints)
    expected = closed_form(ring_laplacian(N), START, SLOTS, len(setpoints))
    # Only rounding separates the two: 400 ticks of a 6 x 6 update.
    np.testing.assert_allclose(setpoints, expected, rtol=0, atol=1e-9)


def test_setpoints_agree_on_the_average_of_the_offset_corrected_start(flight: SimResult) -> None:
    agreement = (START - SLOTS).mean(axis=0)
    step = np.eye(N) - EPS * ring_laplacian(N)
    # The closed form's limit is the average (I - eps L)^k -> 1 1^T / N ...
    limit = np.linalg.matrix_power(step, 100_000) @ (START - SLOTS)
    np.testing.assert_allclose(limit, np.tile(agreement, (N, 1)), atol=1e-12)
    # ... and the average itself never moves, tick by tick (L's columns sum to zero).
    corrected = at_ticks(flight, flight.position_setpoints) - SLOTS
    np.testing.assert_allclose(corrected.mean(axis=1), np.tile(agreement, (len(corrected), 1)),
                               atol=1e-12)  # fmt: skip
    # The remaining disagreement is at most (1 - eps lambda_2)^K of the start's.
    lam2 = np.linalg.eigvalsh(ring_laplacian(N))[1]
    bound = (1.0 - EPS * lam2) ** len(corrected) * disagreement((START - SLOTS)[None])[0]
    assert disagreement(corrected[-1:])[0] <= bound * (1 + 1e-9)


def test_formation_error_decays_at_the_rate_of_the_second_eigenvalue(
    flight: SimResult, lag: tuple[float, float]
) -> None:
    laplacian = ring_laplacian(N)
    eigenvalues, modes = np.linalg.eigh(laplacian)
    lam2 = eigenvalues[1]
    rate = -np.log(1.0 - EPS * lam2) / DT  # 1/s
    # The drones' own formation error: of measured positions, not setpoints.
    window = (flight.time >= WINDOW_START) & (flight.time <= DURATION - DT)
    error = disagreement(flight.positions - SLOTS)[window]
    fitted = -np.polyfit(flight.time[window], np.log(error), 1)[0]
    # Tolerance. The positions follow the setpoints delayed by the loop's lag tau, so
    # at the window's start they carry the faster Laplacian modes (lambda > lambda_2)
    # with the weight w those had in the setpoints at WINDOW_START - tau, and the loop's
    # start-up transient, decaying at least as e^(-t / tau). A log-slope fitted over a
    # window of length T to a function within +-2w of zero is off by at most 6 w / T
    # (least squares: |slope| <= 3 max|f| / T).
    tau = max(lag)
    k = int((WINDOW_START - tau) / DT)
    e = np.linalg.matrix_power(np.eye(N) - EPS * laplacian, k) @ (START - SLOTS)
    weights = modes.T @ e  # per mode, (N, 3)
    slow = np.isclose(eigenvalues, lam2)
    fast = ~slow & (eigenvalues > 1e-9)
    w = np.linalg.norm(weights[fast]) / np.linalg.norm(weights[slow])
    w += np.exp(-WINDOW_START / tau)
    span = flight.time[window][-1] - flight.time[window][0]
    tolerance = 6.0 * w / span
    assert tolerance < 0.05 * rate  # the bound is tight enough to say something
    assert abs(fitted - rate) <= tolerance, (fitted, rate, tolerance)


def test_each_drone_trails_its_closed_form_setpoint_by_the_loop_lag(
    flight: SimResult, lag: tuple[float, float]
) -> None:
    setpoints = at_ticks(flight, flight.position_setpoints)
    ticks = np.arange(len(setpoints)) * DT
    expected = closed_form(ring_laplacian(N), START, SLOTS, len(setpoints))
    late = flight.time >= WINDOW_START
    rate = -np.log(1.0 - EPS * np.linalg.eigvalsh(ring_laplacian(N))[1]) / DT
    for axis, tau in ((0, lag[0]), (1, lag[0]), (2, lag[1])):
        delayed = np.column_stack(
            [np.interp(flight.time - tau, ticks, expected[:, i, axis]) for i in range(N)]
        )
        speed = np.abs(np.gradient(expected[:, :, axis], DT, axis=0))[ticks >= WINDOW_START - tau]
        # x(t) = p(t - tau) is the first-order term of the loop's response to a slowly
        # moving setpoint (the ramp lag); what is left is second order, (rate tau)
        # times the first-order term tau |p'|.
        first_order = tau * speed.max()
        tolerance = rate * tau * first_order
        error = np.abs(flight.positions[late, :, axis] - delayed[late])
        assert error.max() <= tolerance, (axis, error.max(), tolerance)
        # Without the lag the drones would be off by the first-order term itself.
        unlagged = np.abs(
            flight.positions[late, :, axis] - flight.position_setpoints[late, :, axis]
        )
        assert unlagged.max() > tolerance


def test_the_page_example_flies_the_tree_by_the_closed_form() -> None:
    namespace: dict[str, object] = {}
    for block in page_blocks():
        exec(block, namespace)  # noqa: S102 - our own docs page
    result: SimResult = namespace["result"]  # type: ignore[assignment]
    start = np.asarray(namespace["start"])
    slots = np.asarray(namespace["slots"])
    scenario = namespace["scenario"]
    ids = [d.id for d in scenario.drones]  # type: ignore[attr-defined]
    # The tree's Laplacian from the built-in file's parent names, both ways.
    parents = {d.id: d.parent for d in formflight.load_scenario("hierarchical-formation").drones}
    laplacian = np.zeros((len(ids), len(ids)))
    for child, parent in parents.items():
        if parent is not None:
            i, j = ids.index(child), ids.index(parent)
            laplacian[[i, j], [j, i]] -= 1.0
            laplacian[[i, j], [i, j]] += 1.0
    setpoints = at_ticks(result, result.position_setpoints)
    eps = 1.0 * DT  # the page's gain of 1 /s
    np.testing.assert_allclose(
        setpoints, closed_form(laplacian, start, slots, len(setpoints), eps), rtol=0, atol=1e-9
    )


def test_an_unstable_gain_is_refused() -> None:
    links = Links.undirected([(i, (i + 1) % N) for i in range(N)])
    with pytest.raises(InvalidArgumentError, match="consensus: gain"):
        consensus_planner_class()(links, SLOTS, gain=10.0, dt=DT)  # 0.5 * 2 links = 1
