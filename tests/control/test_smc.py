"""SMC with a PD outer loop and a lead compensator, eqs (46)-(61).

Oracles: the piecewise definition of eq. (50); the reaching condition
``s s_dot < 0`` with ``s_dot`` from the plant's own state derivative by the
chain rule (not from the controller's eqs 52-57); scipy's discretisation of
the lead's transfer function; closed-loop flights on the nonlinear plant; the
symmetry of eqs (1)-(6) about the vertical.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.signal as sig

from formflight.control.laws import apply
from formflight.control.smc import (
    SMCPDGains,
    attitude_reference,
    design_smc_pd,
    lead_step,
    sat,
    sliding_inputs,
)
from formflight.dynamics import layout as L
from formflight.dynamics.model import state_derivative
from formflight.dynamics.params import QuadParams
from formflight.errors import ScenarioError
from formflight.io.controller import design_controller
from formflight.metrics.step import step_metrics
from formflight.result import FLYING
from formflight.simulation import run
from tests.cli.test_cli import ff
from tests.conftest import Tables, make_scenario

PARAMS = QuadParams()
DT = 0.005
SMC: Tables = {"controller": {"type": "smc"}}


# --- eq. (50) ----------------------------------------------------------------


@pytest.mark.parametrize("v", [-7.0, -1.5, -1.0, -0.3, 0.0, 1e-9, 0.42, 1.0, 1.0001, 30.0])
def test_saturation_is_linear_inside_the_layer_and_the_sign_outside(v: float) -> None:
    expected = v if abs(v) <= 1.0 else math.copysign(1.0, v)
    assert sat(v) == expected


def test_switching_term_is_bounded_by_the_reaching_gain() -> None:
    # At rest far from the references, s is deep outside every layer: the input
    # is the equivalent control (the hover input, zero moments) minus k K sign(s).
    gains = design_smc_pd(PARAMS, DT)
    x = np.zeros(L.N_STATE)
    x[L.Z] = 5.0
    u = np.empty(L.N_INPUT)
    sliding_inputs(gains.packed(), x, -0.3, 0.3, 2.0, 10.0, u)
    m, g = PARAMS.mass, PARAMS.g
    k = gains.k
    # Below z_r, roll short of phi_r, pitch past theta_r, yaw short of psi_r:
    expected = [m * g + k[0] * m, k[1] * PARAMS.jx, -k[2] * PARAMS.jy, k[3] * PARAMS.jz]
    np.testing.assert_allclose(u, expected, rtol=1e-12)


# --- reaching condition, eqs (58)-(60) ------------------------------------------

# (input name, the state its error is on, the input index)
_SURFACES = (
    ("T", L.Z, L.T),
    ("Mx", L.PHI, L.MX),
    ("My", L.THETA, L.MY),
    ("Mz", L.PSI, L.MZ),
)


def _surface(gains: SMCPDGains, x: np.ndarray, ref: dict[int, float], u: np.ndarray) -> np.ndarray:
    """s = c e + e_dot for the four surfaces, e_dot from the plant's state derivative."""
    xdot = state_derivative(PARAMS, x, u)
    return np.array(
        [gains.c[j] * (x[i] - ref[i]) + xdot[i] for _, i, j in _SURFACES]
    )  # the references are drawn within half a turn of the yaw: no wrap needed


def _random_near_hover(rng: np.random.Generator) -> tuple[np.ndarray, dict[int, float]]:
    x = np.zeros(L.N_STATE)
    x[L.VEL_BODY] = rng.uniform(-1.0, 1.0, 3)
    x[L.RATE_BODY] = rng.uniform(-1.0, 1.0, 3)
    x[L.THETA], x[L.PHI] = rng.uniform(-0.25, 0.25, 2)
    x[L.PSI] = rng.uniform(-math.pi, math.pi)
    x[L.POS] = rng.uniform(-2.0, 2.0, 3) + [0.0, 0.0, 5.0]
    ref = {
        L.THETA: rng.uniform(-0.3, 0.3),
        L.PHI: rng.uniform(-0.3, 0.3),
        L.PSI: x[L.PSI] + rng.uniform(-1.5, 1.5),
        L.Z: x[L.Z] + rng.uniform(-1.0, 1.0),
    }
    return x, ref


def test_reaching_condition_holds_outside_the_boundary_layer() -> None:
    """s_dot by the chain rule on eqs (1)-(6): d/dt s(x) = grad s . f(x, u).

    ``s`` depends on the state only (its rates are eqs 5-6, free of u), so
    ``s_dot`` is its derivative along the plant's flow, a central difference
    of ``s(x +- h f(x, u))`` with the SMC's input u held and the references
    held, independent of the controller's own eqs (52)-(57).
    """
    gains = design_smc_pd(PARAMS, DT)
    packed = gains.packed()
    rng = np.random.default_rng(11)
    u = np.empty(L.N_INPUT)
    outside = np.zeros(4, dtype=int)
    h = 1e-6
    for _ in range(2000):
        x, ref = _random_near_hover(rng)
        sliding_inputs(packed, x, ref[L.THETA], ref[L.PHI], ref[L.PSI], ref[L.Z], u)
        f = state_derivative(PARAMS, x, u)
        s = _surface(gains, x, ref, u)
        s_dot = (_surface(gains, x + h * f, ref, u) - _surface(gains, x - h * f, ref, u)) / (2 * h)
        out = np.abs(s) > gains.beta
        outside += out
        prod = s * s_dot
        assert np.all(prod[out] < 0.0), (x, ref, s, s_dot)
    # Each surface was tested outside its layer many times.
    assert np.all(outside > 300), outside


def test_yaw_error_is_wrapped() -> None:
    gains = design_smc_pd(PARAMS, DT).packed()
    x = np.zeros(L.N_STATE)
    x[L.PSI] = 3.0
    near, far = np.empty(L.N_INPUT), np.empty(L.N_INPUT)
    sliding_inputs(gains, x, 0.0, 0.0, -3.1, 5.0, near)
    sliding_inputs(gains, x, 0.0, 0.0, -3.1 + 2 * math.pi, 5.0, far)
    np.testing.assert_allclose(near, far, rtol=1e-12)
    # Yaw 3.0 is 0.18 rad short of -3.1 the short way round: a positive yaw torque.
    assert near[L.MZ] > 0.0


# --- lead compensator, eq. (47) ----------------------------------------------


@pytest.mark.parametrize(("zero", "pole", "dt"), [(4.0, 8.0, 0.005), (1.0, 20.0, 0.02)])
def test_discretised_lead_matches_its_transfer_function(
    zero: float, pole: float, dt: float
) -> None:
    gains = design_smc_pd(PARAMS, dt, lead_zero=zero, lead_pole=pole)
    n = 400
    a, b, c, d, _ = sig.cont2discrete(sig.tf2ss([1.0, zero], [1.0, pole]), dt, method="zoh")
    _, y_ref, _ = sig.dlsim((a, b, c, d, dt), np.ones(n))
    packed = gains.packed()
    mem = np.zeros(2)
    y = np.array([lead_step(packed, 1.0, mem, 0) for _ in range(n)])
    np.testing.assert_allclose(y, y_ref[:, 0], rtol=1e-12, atol=1e-14)
    assert y[-1] == pytest.approx(zero / pole, rel=1e-6)  # DC gain z / p
    assert mem[1] == 0.0  # the other channel is untouched


def test_outer_loop_passes_the_pd_output_through_the_lead() -> None:
    # A drone at rest 3 cm from its setpoint, yaw 0.6: the PD output is a
    # constant acceleration; its heading-frame components go through G(s).
    zero, pole, yaw = 3.0, 9.0, 0.6
    on = design_smc_pd(PARAMS, DT, lead_zero=zero, lead_pole=pole)
    off = design_smc_pd(PARAMS, DT, lead=False)
    x = np.zeros(L.N_STATE)
    x[L.PSI] = yaw
    x[L.Z] = 5.0
    sp = np.array([0.02, -0.03, 5.0, 0.4])
    ex, ey = sp[L.SP_X], sp[L.SP_Y]
    hx = on.kp * (math.cos(yaw) * ex + math.sin(yaw) * ey)  # heading-frame PD output
    hy = on.kp * (-math.sin(yaw) * ex + math.cos(yaw) * ey)
    n = 300
    a, b, c, d, _ = sig.cont2discrete(sig.tf2ss([1.0, zero], [1.0, pole]), DT, method="zoh")
    _, step, _ = sig.dlsim((a, b, c, d, DT), np.ones(n))
    mem = np.zeros(2)
    g = PARAMS.g
    for k in range(n):
        theta_r, phi_r, psi_r, z_r = attitude_reference(on.packed(), x, sp, mem)
        fx, fy = hx * step[k, 0], hy * step[k, 0]
        assert theta_r == pytest.approx(math.atan(-fx / g), rel=1e-9)
        assert phi_r == pytest.approx(math.atan(fy * math.cos(theta_r) / g), rel=1e-9)
        assert (psi_r, z_r) == (0.4, 5.0)
    mem_off = np.zeros(2)
    theta_r, phi_r, _, _ = attitude_reference(off.packed(), x, sp, mem_off)
    assert theta_r == pytest.approx(math.atan(-hx / g), rel=1e-12)
    assert np.all(mem_off == 0.0)


def test_tilt_of_the_reference_is_limited() -> None:
    gains = design_smc_pd(PARAMS, DT, max_tilt=0.3, lead=False)
    x = np.zeros(L.N_STATE)
    sp = np.array([30.0, 40.0, 0.0, 0.0])
    theta_r, phi_r, _, _ = attitude_reference(gains.packed(), x, sp, np.zeros(2))
    assert math.acos(math.cos(theta_r) * math.cos(phi_r)) == pytest.approx(0.3, rel=1e-12)
    # Direction kept: +x needs negative pitch, +y positive roll, in the ratio 3 : 4.
    assert theta_r < 0 < phi_r
    assert -math.tan(theta_r) / (math.tan(phi_r) / math.cos(theta_r)) == pytest.approx(0.75)


# --- closed loop on the nonlinear plant ---------------------------------------


def _one_drone(goal: tuple[float, float, float], yaw: float = 0.0) -> list[Tables]:
    return [
        {
            "id": "a",
            "initial_position": [0.0, 0.0, 5.0],
            "initial_yaw": yaw,
            "waypoints": [{"time": 0.5, "position": list(goal), "yaw": yaw}],
        }
    ]


def _tilt(states: np.ndarray) -> np.ndarray:
    return np.arccos(np.cos(states[..., L.THETA]) * np.cos(states[..., L.PHI]))


def test_hover_is_held_to_the_millimetre() -> None:
    noise = {"sensor_noise": {"position": 0.001, "attitude": 0.001, "velocity": 0.005}}
    drone = _one_drone((0.0, 0.0, 5.0), yaw=0.3)
    for extra, tol in (({}, 1e-9), (noise, 3e-3)):
        res = run(make_scenario(drone, duration=4.0, extra={**SMC, **extra}))
        assert res.controller == "smc"
        dev = np.abs(res.positions[:, 0] - [0.0, 0.0, 5.0])
        assert dev.max() < tol, (extra, dev.max())
        assert np.all(res.status == FLYING)


@pytest.mark.parametrize("lead", [True, False])
def test_one_metre_step_is_tracked_without_oscillation(lead: bool) -> None:
    extra = {"controller": {"type": "smc", "smc": {"lead": lead}}}
    res = run(make_scenario(_one_drone((1.0, 0.0, 5.0)), duration=8.0, extra=extra))
    m = step_metrics(res.time, res.positions[:, 0], res.position_setpoints[:, 0])
    assert np.all(res.status == FLYING)
    assert np.linalg.norm(res.positions[-1, 0] - [1.0, 0.0, 5.0]) < 1e-3
    assert m.settling_time_s < 3.0
    assert m.overshoot_pct < 2.0
    assert _tilt(res.states[:, 0]).max() < 0.36  # the reference's limit, 0.35 rad
    assert np.abs(res.positions[:, 0, L.Z - L.X] - 5.0).max() < 0.02


def test_diagonal_step_and_heavier_plant_are_tracked(step_drone: Tables) -> None:
    # Plant 20 % heavier than the controller's model: no integral action, so a
    # small altitude offset remains (docs/control.md), but no crash.
    drone = {**step_drone, "plant": {"mass": 0.96}}
    res = run(make_scenario([drone], duration=8.0, extra=SMC))
    assert np.all(res.status == FLYING)
    err = res.positions[-1, 0] - [1.0, -1.0, 5.5]
    assert np.linalg.norm(err[:2]) < 1e-3
    assert -0.05 < err[2] < 0.0
    assert _tilt(res.states[:, 0]).max() < 0.5


def test_step_at_any_heading_is_the_same_step_turned() -> None:
    """Eqs (1)-(6) are symmetric about the vertical: a step along the nose at
    yaw 0.7 is the yaw-0 step turned by 0.7 (the outer loop's heading frame)."""
    yaw = 0.7
    c, s = math.cos(yaw), math.sin(yaw)
    base = run(make_scenario(_one_drone((1.0, 0.0, 5.0)), duration=4.0, extra=SMC))
    turned = run(make_scenario(_one_drone((c, s, 5.0), yaw=yaw), duration=4.0, extra=SMC))
    p0 = base.positions[:, 0]
    p1 = turned.positions[:, 0]
    np.testing.assert_allclose(p1[:, 0], c * p0[:, 0] - s * p0[:, 1], atol=1e-6)
    np.testing.assert_allclose(p1[:, 1], s * p0[:, 0] + c * p0[:, 1], atol=1e-6)
    np.testing.assert_allclose(p1[:, 2], p0[:, 2], atol=1e-6)


def test_apply_over_a_swarm_equals_rows() -> None:
    gains = design_smc_pd(PARAMS, DT)
    rng = np.random.default_rng(2)
    rows = [_random_near_hover(rng)[0] for _ in range(5)]
    x = np.array(rows)
    sp = np.column_stack([x[:, L.X] + 0.5, x[:, L.Y] - 0.2, x[:, L.Z] + 0.1, x[:, L.PSI]])
    mem = rng.normal(size=(5, 2))
    u, new = apply(gains, x, sp, mem, DT)
    for i in range(5):
        mi = mem[i].copy()
        th, ph, ps, zr = attitude_reference(gains.packed(), x[i], sp[i], mi)
        ui = np.empty(L.N_INPUT)
        sliding_inputs(gains.packed(), x[i], th, ph, ps, zr, ui)
        np.testing.assert_allclose(u[i], ui, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(new[i], mi, rtol=1e-12, atol=1e-15)
    assert gains.initial_memory(x).shape == (5, gains.memory_size)


# --- design, scenario and command line ---------------------------------------


def test_scenario_gains_reach_the_design() -> None:
    smc = {
        "kp": 5.0,
        "kd": 3.0,
        "lead": False,
        "lead_zero": 1.0,
        "lead_pole": 2.0,
        "c": [1.0, 2.0, 3.0, 4.0],
        "k": [5.0, 6.0, 7.0, 8.0],
        "beta": [0.1, 0.2, 0.3, 0.4],
        "max_tilt": 0.2,
    }
    extra = {"controller": {"type": "smc", "smc": smc}}
    sc = make_scenario(_one_drone((0.0, 0.0, 5.0)), extra=extra)
    d = design_controller(sc.controller, sc.model, 0.01)
    assert isinstance(d, SMCPDGains)
    assert (d.kp, d.kd, d.lead, d.lead_zero, d.lead_pole, d.max_tilt, d.dt) == (
        5.0, 3.0, False, 1.0, 2.0, 0.2, 0.01,
    )  # fmt: skip
    np.testing.assert_array_equal(d.c, [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(d.k, [5.0, 6.0, 7.0, 8.0])
    np.testing.assert_array_equal(d.beta, [0.1, 0.2, 0.3, 0.4])
    # The name overrides the scenario's type, both ways.
    assert design_controller(sc.controller, sc.model, 0.01, "lqr").name == "lqr"


@pytest.mark.parametrize(
    ("table", "words"),
    [
        ({"lead_zero": 9.0, "lead_pole": 3.0}, ("controller.smc", "lead_zero")),
        ({"gain": 1.0}, ("controller.smc.gain",)),
        ({"c": [1.0, 2.0]}, ("controller.smc.c",)),
    ],
)
def test_bad_smc_tables_are_rejected(table: Tables, words: tuple[str, ...]) -> None:
    extra = {"controller": {"type": "smc", "smc": table}}
    with pytest.raises(ScenarioError) as err:
        make_scenario(_one_drone((0.0, 0.0, 5.0)), extra=extra)
    for w in words:
        assert w in str(err.value)


def test_design_rejects_a_lead_with_its_pole_below_its_zero() -> None:
    with pytest.raises(ValueError, match="lead_zero"):
        design_smc_pd(PARAMS, DT, lead_zero=5.0, lead_pole=2.0)


def test_cli_runs_the_step_response_under_smc() -> None:
    res = ff("run", "step-response", "--controller", "smc", "--json")
    assert res.returncode == 0, res.stderr
    payload = json.loads(res.stdout)
    assert payload["controller"] == "smc"
    drone = payload["metrics"]["drones"][0]
    assert drone["status"] == "flying"
    assert drone["final_error_m"] < 1e-3
    assert drone["settling_time_s"] < 3.0
    assert drone["overshoot_pct"] < 2.0


def test_the_outer_loop_damps_the_world_velocity_of_eq5_at_a_tilted_state() -> None:
    # Near level flight the body-to-world rotation barely matters, so a wrong term in it
    # flew unnoticed (mutation testing: cos(psi) * cos(phi) -> cos(psi) / cos(phi)). Here
    # the drone is rolled, pitched and yawed, moving along all three body axes; with the
    # setpoint at its position, eq. (46) asks for a = -kd * (world velocity), which the
    # model's own position rates (state_derivative, eq. 5) give independently.
    kd = 0.5
    gains = design_smc_pd(PARAMS, DT, kd=kd, max_tilt=1.5, lead=False)
    x = np.zeros(L.N_STATE)
    x[L.THETA], x[L.PHI], x[L.PSI] = 0.3, 0.5, 0.7
    x[L.VX], x[L.VY], x[L.VZ] = 0.4, -0.9, 0.6
    x[L.X], x[L.Y], x[L.Z] = 1.0, 2.0, 5.0
    sp = np.array([1.0, 2.0, 5.0, 0.0])
    theta_r, phi_r, _, _ = attitude_reference(gains.packed(), x, sp, np.zeros(2))
    g = PARAMS.g
    hx, hy = -g * math.tan(theta_r), g * math.tan(phi_r) / math.cos(theta_r)
    cps, sps = math.cos(x[L.PSI]), math.sin(x[L.PSI])
    a_world = np.array([cps * hx - sps * hy, sps * hx + cps * hy])  # out of the heading frame
    rates = state_derivative(PARAMS, x[None, :], np.zeros((1, L.N_INPUT)))[0]
    np.testing.assert_allclose(a_world, -kd * rates[[L.X, L.Y]], rtol=1e-12, atol=1e-12)
