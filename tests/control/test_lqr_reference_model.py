"""LQR-I with the reference-model integral error, and the heading-frame law."""

from __future__ import annotations

import numpy as np

from formflight.control.lqr import design_lqr_integral, zoh
from formflight.dynamics import QuadParams, linearize
from formflight.dynamics import layout as L
from formflight.io.scenario import Scenario
from formflight.simulation import run
from tests.conftest import Tables, drone, make_scenario

STEP = [drone("a", (0.0, 0.0, 5.0), (0.0, (0.5, -0.3, 5.4)))]


def _linear(extra: Tables | None = None, duration: float = 3.0) -> Scenario:
    extra = {"simulation": {"dt_log": 0.005}, **(extra or {})}
    return make_scenario(STEP, duration=duration, plant="linear", extra=extra)


def test_nominal_linear_plant_follows_the_model_and_the_integrator_stays_idle() -> None:
    """On the plant the controller was designed for, the drone *is* the reference
    model, so the response equals the closed loop without integrator,
    x[k+1] = (A_d - B_d K_p) x[k] + B_d K_p x_hat, from an independent recursion."""
    result = run(_linear())
    p, dt = QuadParams(), 0.005
    sc = _linear()
    lqr = sc.controller.lqr
    gains = design_lqr_integral(
        p, np.concatenate([lqr.q_integral, lqr.q_state]), np.array(lqr.r), dt
    )
    ad, bd = zoh(*linearize(p), dt)
    x = np.zeros(L.N_STATE)
    x[L.POS] = [0.0, 0.0, 5.0]
    x_hat = np.zeros(L.N_STATE)
    x_hat[L.POS] = [0.5, -0.3, 5.4]
    expected = []
    for _ in result.time:
        expected.append(x[L.POS].copy())
        x = ad @ x - bd @ (gains.kp @ (x - x_hat))
    np.testing.assert_allclose(result.positions[:, 0], np.array(expected), atol=1e-9)


def test_integral_action_still_removes_a_mass_mismatch() -> None:
    extra = {"mismatch": {"mass_scale": [1.3, 1.3]}}
    result = run(_linear(extra, duration=12.0))
    np.testing.assert_allclose(result.positions[-1, 0], [0.5, -0.3, 5.4], atol=2e-3)


def _yawed(yaw: float) -> Scenario:
    c, s = np.cos(yaw), np.sin(yaw)
    gx, gy = c * 1.0 - s * 0.5, s * 1.0 + c * 0.5
    step = {"time": 0.2, "position": [float(gx), float(gy), 5.3], "yaw": yaw}
    return make_scenario(
        [drone("a", (0.0, 0.0, 5.0), initial_yaw=yaw, waypoints=[step])], duration=4.0
    )


def test_the_law_is_symmetric_under_yaw() -> None:
    """Eqs (1)-(6) are symmetric about the vertical: a step taken at heading psi is
    the step at heading 0 turned by psi. The heading-frame law keeps that symmetry."""
    base = run(_yawed(0.0)).positions[:, 0]
    yaw = 0.7
    turned = run(_yawed(yaw)).positions[:, 0]
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(turned, base @ rot.T, atol=1e-6)
