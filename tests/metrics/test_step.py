"""Step metrics against python-control's step_info and closed forms."""

from __future__ import annotations

import control
import numpy as np
import pytest

from formflight.metrics.step import step_metrics


def _second_order(t: np.ndarray, zeta: float, wn: float) -> np.ndarray:
    """Unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2) for t >= 0, 0 before."""
    wd = wn * np.sqrt(1 - zeta**2)
    tt = np.maximum(t, 0.0)
    y = 1 - np.exp(-zeta * wn * tt) / np.sqrt(1 - zeta**2) * np.sin(wd * tt + np.arccos(zeta))
    return np.where(t >= 0, y, 0.0)


def _stepped(t, t_step, r0, r1, unit_response):
    """Setpoint switching r0 -> r1 at t_step and a position that starts at rest on r0."""
    r0, r1 = np.asarray(r0, float), np.asarray(r1, float)
    setpoint = np.where((t >= t_step)[:, None], r1, r0)
    position = r0 + unit_response(t - t_step)[:, None] * (r1 - r0)
    return position, setpoint


def _oracle(t, position, t_step, r0, r1, band):
    """python-control's step_info of the motion along the step, from the step on."""
    d = np.asarray(r1, float) - np.asarray(r0, float)
    u = d / np.linalg.norm(d)
    k = int(np.argmax(t >= t_step))
    y = (position[k:] - position[k]) @ u
    return control.step_info(
        y, T=t[k:] - t[k], yfinal=np.linalg.norm(d), SettlingTimeThreshold=band
    )


@pytest.mark.parametrize("band", [0.02, 0.05])
@pytest.mark.parametrize(
    ("r0", "r1"),
    [
        ([0.0, 0.0, 1.0], [2.0, 0.0, 1.0]),  # +x
        ([1.0, -1.0, 2.0], [1.0, -1.0, 0.5]),  # -z
        ([0.0, 0.0, 0.0], [1.0, -2.0, 0.5]),  # oblique
    ],
)
def test_matches_step_info_on_a_single_step(band, r0, r1):
    t = np.arange(0.0, 20.0, 0.01)
    position, setpoint = _stepped(t, 2.0, r0, r1, lambda s: _second_order(s, 0.3, 2.0))
    got = step_metrics(t, position, setpoint, band=band)
    want = _oracle(t, position, 2.0, r0, r1, band)
    assert got.step_time_s == pytest.approx(2.0)
    assert got.settling_time_s == pytest.approx(want["SettlingTime"], abs=1e-9)
    assert got.settled_at_s == pytest.approx(2.0 + want["SettlingTime"], abs=1e-9)
    assert got.rise_time_s == pytest.approx(want["RiseTime"], abs=1e-9)
    assert got.overshoot_pct == pytest.approx(want["Overshoot"], rel=1e-9)
    assert want["Overshoot"] > 30  # the case really overshoots


def test_only_the_last_setpoint_change_is_the_step():
    t = np.arange(0.0, 30.0, 0.01)
    first, setpoint_a = _stepped(t, 1.0, [0, 0, 0], [1, 0, 0], lambda s: _second_order(s, 0.5, 3))
    second, _ = _stepped(t, 12.0, [0, 0, 0], [0, 0, 3], lambda s: _second_order(s, 0.4, 1.5))
    position = first + second
    setpoint = setpoint_a + np.where((t >= 12.0)[:, None], [0.0, 0.0, 3.0], 0.0)
    got = step_metrics(t, position, setpoint)
    want = _oracle(t, position, 12.0, [1, 0, 0], [1, 0, 3], 0.02)
    assert got.step_time_s == pytest.approx(12.0)
    assert got.settling_time_s == pytest.approx(want["SettlingTime"], abs=1e-9)
    assert got.rise_time_s == pytest.approx(want["RiseTime"], abs=1e-9)
    assert got.overshoot_pct == pytest.approx(want["Overshoot"], rel=1e-9)


def test_first_order_closed_form_without_setpoint_change():
    # Constant setpoint, drone starting 1 m below it: the step is at t = 0.
    # y = 1 - exp(-t / tau): settles at tau ln(1 / band), rises in tau ln 9, no overshoot.
    tau, dt = 0.5, 1e-3
    t = np.arange(0.0, 10.0, dt)
    setpoint = np.tile([0.0, 0.0, 2.0], (t.size, 1))
    position = setpoint.copy()
    position[:, 2] = 1.0 + (1 - np.exp(-t / tau))
    got = step_metrics(t, position, setpoint, band=0.05)
    assert got.step_time_s == 0.0
    assert got.settling_time_s == pytest.approx(tau * np.log(20.0), abs=2 * dt)
    assert got.rise_time_s == pytest.approx(tau * np.log(9.0), abs=2 * dt)
    assert got.overshoot_pct == 0.0


def test_no_step_gives_nan():
    t = np.linspace(0.0, 5.0, 51)
    setpoint = np.tile([1.0, 2.0, 3.0], (t.size, 1))
    got = step_metrics(t, setpoint.copy(), setpoint)
    for value in (got.step_time_s, got.settling_time_s, got.rise_time_s, got.overshoot_pct):
        assert np.isnan(value)


def test_never_settled_or_risen_is_nan():
    t = np.linspace(0.0, 5.0, 51)
    setpoint = np.where((t >= 1.0)[:, None], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    position = np.zeros((t.size, 3))
    position[:, 0] = np.clip(0.1 * (t - 1.0), 0.0, None)  # reaches 0.4 m of 1 m
    got = step_metrics(t, position, setpoint)
    assert got.step_time_s == pytest.approx(1.0)
    assert np.isnan(got.settled_at_s) and np.isnan(got.settling_time_s)
    assert np.isnan(got.rise_time_s)
    assert got.overshoot_pct == 0.0


def test_response_one_sample_after_the_step():
    # The position sampled with the new setpoint predates the response; it lands one sample later.
    t = np.linspace(0.0, 2.0, 21)
    setpoint = np.where((t >= 1.0)[:, None], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0])
    position = np.where((t >= 1.05)[:, None], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0])
    got = step_metrics(t, position, setpoint)
    assert got.step_time_s == pytest.approx(1.0)
    assert got.settling_time_s == pytest.approx(0.1)
    assert got.rise_time_s == 0.0
    assert got.overshoot_pct == 0.0


def test_swarm_input_matches_step_info_per_drone():
    t = np.arange(0.0, 15.0, 0.02)
    cases = [
        (1.0, [0, 0, 0], [1, 1, 0], 0.3, 2.0),
        (3.0, [2, 0, 1], [2, 0, 0], 0.6, 1.0),
        (0.5, [0, 0, 0], [0, -3, 0], 0.2, 3.0),
    ]
    pos, sp = zip(
        *(
            _stepped(t, ts, r0, r1, lambda s, z=z, w=w: _second_order(s, z, w))
            for ts, r0, r1, z, w in cases
        ),
        strict=True,
    )
    got = step_metrics(t, np.stack(pos, axis=1), np.stack(sp, axis=1))
    assert np.shape(got.settling_time_s) == (3,)
    for i, (ts, r0, r1, _, _) in enumerate(cases):
        want = _oracle(t, pos[i], ts, r0, r1, 0.02)
        assert got.step_time_s[i] == pytest.approx(ts)
        assert got.settling_time_s[i] == pytest.approx(want["SettlingTime"], abs=1e-9)
        assert got.rise_time_s[i] == pytest.approx(want["RiseTime"], abs=1e-9)
        assert got.overshoot_pct[i] == pytest.approx(want["Overshoot"], rel=1e-9)


def test_step_time_measures_a_ramped_setpoint_from_that_time() -> None:
    # The setpoint ramps 0 -> 1 m over t in [1, 2]: its last change is a tiny
    # increment, so only an explicit step time measures the whole move.
    t = np.arange(0.0, 10.0, 0.01)
    r = np.clip(t - 1.0, 0.0, 1.0)
    p = np.where(t < 1.0, 0.0, 1.0 - np.exp(-(t - 1.0) / 0.5))
    pos = np.zeros((t.size, 3))
    sp = np.zeros((t.size, 3))
    pos[:, 0], sp[:, 0] = p, r
    m = step_metrics(t, pos, sp, band=0.02, step_time=1.0)
    outside = np.flatnonzero(np.abs(p - 1.0) >= 0.02)
    expected = t[outside[-1] + 1] - 1.0  # brute force over the samples
    assert m.step_time_s == pytest.approx(1.0)
    assert m.settling_time_s == pytest.approx(expected)
    last_change = step_metrics(t, pos, sp, band=0.02)
    assert last_change.step_time_s > 1.9  # the default sees only the end of the ramp
