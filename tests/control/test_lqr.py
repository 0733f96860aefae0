"""LQR with integral action, eqs (40)-(44), against python-control.

Our augmented state is ``xa = [xi, x]`` with ``xi = int (r - C x) dt`` and the
law ``u = u0 + Ki xi - Kp (x - x_hat)``. python-control's ``lqr(...,
integral_action=C)`` uses ``[x, z]`` with ``z' = C x`` (``dlqr``: ``z[k+1] =
z[k] + C x[k]``) and ``u = -K [x, z]``. In deviation form (r = 0) the two are
related by ``xa = S [x, z]``, so ``Q_pc = S^T Q S`` and ``K_ours = K_pc S^-1``.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from formflight.control.laws import apply
from formflight.control.lqr import design_lqr_integral, sampled_augmented_model
from formflight.dynamics import layout as L
from formflight.dynamics.linear import linearize, position_output
from formflight.dynamics.params import QuadParams
from formflight.io.scenario import parse_scenario
from formflight.simulation import run

# The integral of eq. (42) as printed, with the 5 m s clamp these tests were written
# for; a scenario's [controller.lqr] (and the design's defaults) use the reference model.
EQ42 = {"integral_limit": 5.0, "integral_error": "setpoint"}

NI = 3  # integrator states, one per position axis
NA = NI + L.N_STATE

# The weights of the built-in step-response scenario (formflight's choice).
Q_DEFAULT = np.diag(
    [0.01, 0.01, 0.01, 10.0, 10.0, 10.0, 0.1, 0.1, 0.1, 1.0, 1.0, 1.0, 30.0, 30.0, 30.0]
)
R_DEFAULT = np.diag([3.0, 100.0, 100.0, 100.0])


def _random_weights(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A full (non-diagonal) positive definite Q (15 x 15) and R (4 x 4)."""
    rng = np.random.default_rng(seed)
    g = rng.normal(size=(NA, NA))
    q = g @ g.T / NA + np.diag(rng.uniform(0.1, 5.0, NA))
    h = rng.normal(size=(L.N_INPUT, L.N_INPUT))
    r = h @ h.T / 4 + np.diag(rng.uniform(1.0, 50.0, L.N_INPUT))
    return q, r


WEIGHTS = {"default": (Q_DEFAULT, R_DEFAULT), "full": _random_weights(3)}


def _s_matrix(integrator_scale: float) -> np.ndarray:
    """S with ``[xi, x] = S [x, z]`` where ``xi = -integrator_scale * z``."""
    s = np.zeros((NA, NA))
    s[:NI, L.N_STATE :] = -integrator_scale * np.eye(NI)
    s[NI:, : L.N_STATE] = np.eye(L.N_STATE)
    return s


def _split(k_ours: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Kp, Ki) from a gain on ``[xi, x]`` with ``u - u0 = -k xa``: Ki = -k_xi."""
    return k_ours[:, NI:], -k_ours[:, :NI]


def _zoh(params: QuadParams, dt: float) -> tuple[np.ndarray, np.ndarray]:
    a, b = linearize(params)
    sysd = control.c2d(control.ss(a, b, np.eye(L.N_STATE), 0), dt, "zoh")
    return np.asarray(sysd.A), np.asarray(sysd.B)


def _sampled_augmented(params: QuadParams, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH plant from python-control plus the forward-Euler integrator xi+ = xi - dt C x."""
    ad, bd = _zoh(params, dt)
    aa = np.eye(NA)
    aa[:NI, NI:] = -dt * position_output()
    aa[NI:, NI:] = ad
    ba = np.zeros((NA, L.N_INPUT))
    ba[NI:] = bd
    return aa, ba


def _gain_matrix(gains) -> np.ndarray:
    """The gain on ``[xi, x]`` of a design: ``u - u0 = -[-Ki, Kp] xa``."""
    return np.hstack([-gains.ki, gains.kp])


# 8. Continuous design against control.lqr with integral action.


@pytest.mark.parametrize("weights", WEIGHTS, ids=list(WEIGHTS))
@pytest.mark.parametrize("params", [QuadParams(), QuadParams(mass=1.3, jx=3e-3, jz=2e-3)])
def test_continuous_design_matches_python_control(weights: str, params: QuadParams) -> None:
    q, r = WEIGHTS[weights]
    a, b = linearize(params)
    c = position_output()
    s = _s_matrix(1.0)  # xi = -z
    q_pc = s.T @ q @ s
    k_pc, _, _ = control.lqr(control.ss(a, b, np.eye(L.N_STATE), 0), q_pc, r, integral_action=c)
    # u = -Kx x - Kz z = -Kx x + Kz xi: python-control's z-columns are our Ki.
    kp_expected = k_pc[:, : L.N_STATE]
    ki_expected = k_pc[:, L.N_STATE :]
    gains = design_lqr_integral(params, q, r, **EQ42)
    assert gains.dt is None
    assert gains.kp.shape == (L.N_INPUT, L.N_STATE)
    assert gains.ki.shape == (L.N_INPUT, NI)
    np.testing.assert_allclose(gains.kp, kp_expected, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(gains.ki, ki_expected, rtol=1e-6, atol=1e-8)
    np.testing.assert_array_equal(gains.u0, [params.mass * params.g, 0.0, 0.0, 0.0])


def test_continuous_design_accepts_diagonal_vectors() -> None:
    p = QuadParams()
    full = design_lqr_integral(p, Q_DEFAULT, R_DEFAULT, **EQ42)
    diag = design_lqr_integral(p, np.diag(Q_DEFAULT), np.diag(R_DEFAULT), **EQ42)
    np.testing.assert_array_equal(full.kp, diag.kp)
    np.testing.assert_array_equal(full.ki, diag.ki)


# 9. Discrete design against control.dlqr on the sampled augmented system.


@pytest.mark.parametrize("weights", WEIGHTS, ids=list(WEIGHTS))
def test_discrete_design_matches_dlqr(weights: str) -> None:
    p = QuadParams()
    dt = 0.005
    q, r = WEIGHTS[weights]
    aa, ba = _sampled_augmented(p, dt)
    k, _, _ = control.dlqr(aa, ba, q, r)
    kp_expected, ki_expected = _split(k)
    gains = design_lqr_integral(p, q, r, dt=dt, **EQ42)
    assert gains.dt == dt
    np.testing.assert_allclose(gains.kp, kp_expected, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(gains.ki, ki_expected, rtol=1e-6, atol=1e-8)


def test_discrete_design_matches_dlqr_integral_action() -> None:
    # python-control's own augmentation z[k+1] = z[k] + C x[k] is ours with xi = -dt z.
    p = QuadParams()
    dt = 0.005
    q, r = WEIGHTS["full"]
    ad, bd = _zoh(p, dt)
    s = _s_matrix(dt)
    k_pc, _, _ = control.dlqr(ad, bd, s.T @ q @ s, r, integral_action=position_output())
    kp_expected, ki_expected = _split(k_pc @ np.linalg.inv(s))
    gains = design_lqr_integral(p, q, r, dt=dt, **EQ42)
    np.testing.assert_allclose(gains.kp, kp_expected, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(gains.ki, ki_expected, rtol=1e-6, atol=1e-8)


def test_sampled_augmented_model_matches_c2d() -> None:
    p = QuadParams()
    for dt in (0.005, 0.05):
        aa, ba = sampled_augmented_model(p, dt)
        aa_pc, ba_pc = _sampled_augmented(p, dt)
        np.testing.assert_allclose(aa, aa_pc, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(ba, ba_pc, rtol=1e-10, atol=1e-12)


# 10. A closed-loop step on the linear plant against the discrete closed loop.

STEP_SCENARIO = """
schema_version = 1
name = "lqr-linear-step"
duration = 3.0

[simulation]
dt_physics = 0.001
dt_control = 0.005
dt_planner = 0.05
dt_log = 0.005
plant = "linear"
mixer = "plus"

[controller]
type = "lqr"

[controller.lqr]
design = "discrete"
integral_error = "setpoint"
q_integral = [0.01, 0.01, 0.01]
q_state = [10.0, 10.0, 10.0, 0.1, 0.1, 0.1, 1.0, 1.0, 1.0, 30.0, 30.0, 30.0]
r = [3.0, 100.0, 100.0, 100.0]
integral_limit = 5.0

[[drones.list]]
id = "d0"
initial_position = [0.0, 0.0, 5.0]
waypoints = [{ time = 0.0, position = [0.4, -0.2, 5.4] }]
"""
START = np.array([0.0, 0.0, 5.0])
TARGET = np.array([0.4, -0.2, 5.4])


def test_closed_loop_step_matches_discrete_recursion() -> None:
    p = QuadParams()
    dt = 0.005
    result = run(parse_scenario(STEP_SCENARIO))
    n_steps = round(3.0 / dt)
    assert result.states.shape == (n_steps + 1, 1, L.N_STATE)
    np.testing.assert_allclose(result.time, np.arange(n_steps + 1) * dt, atol=1e-12)

    # The same gains as the scenario's, designed here (test 9 checks them).
    gains = design_lqr_integral(p, Q_DEFAULT, R_DEFAULT, dt=dt, **EQ42)
    aa, ba = _sampled_augmented(p, dt)
    k = _gain_matrix(gains)
    a_cl = aa - ba @ k
    # Deviation from the setpoint: the position columns of A are zero, so the
    # plant is invariant to a shift of position.
    xa = np.zeros(NA)
    xa[NI + L.X : NI + L.Z + 1] = START - TARGET
    states = np.empty((n_steps + 1, L.N_STATE))
    inputs = np.empty((n_steps + 1, L.N_INPUT))
    integrals = np.empty((n_steps + 1, NI))
    for j in range(n_steps + 1):
        # Log slot j holds the state at t = j dt, before step j is taken.
        states[j] = xa[NI:]
        integrals[j] = xa[:NI]
        inputs[j] = gains.u0 - k @ xa
        xa = a_cl @ xa
    states[:, L.POS] += TARGET

    # No saturation, no anti-windup clamp: python-control's model has neither.
    t_max = p.max_rotor_thrust
    thrusts = result.rotor_thrusts[:, 0]
    assert thrusts.min() > 0.05 * t_max and thrusts.max() < 0.95 * t_max
    assert np.abs(integrals).max() < 0.5 * gains.integral_limit

    np.testing.assert_allclose(result.positions[:, 0], states[:, L.POS], rtol=0, atol=1e-6)
    np.testing.assert_allclose(result.states[:, 0], states, rtol=0, atol=1e-6)
    np.testing.assert_allclose(result.inputs[:, 0], inputs, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(
        result.position_setpoints[:, 0], np.tile(TARGET, (n_steps + 1, 1))
    )
    # The step moved the drone most of the way, so the comparison is not trivial.
    assert np.linalg.norm(result.positions[-1, 0] - TARGET) < 0.1 * np.linalg.norm(TARGET - START)


def test_closed_loop_step_matches_forced_response() -> None:
    # The same loop as a python-control discrete system driven by the reference.
    p = QuadParams()
    dt = 0.005
    result = run(parse_scenario(STEP_SCENARIO))
    gains = design_lqr_integral(p, Q_DEFAULT, R_DEFAULT, dt=dt, **EQ42)
    aa, ba = _sampled_augmented(p, dt)
    a_cl = aa - ba @ _gain_matrix(gains)
    # With the reference r as input: xi+ = xi + dt (r - C x), u - u0 includes Kp_pos r.
    b_r = np.zeros((NA, 3))
    b_r[:NI] = dt * np.eye(3)
    b_r += ba @ gains.kp[:, L.X : L.Z + 1]
    c_out = np.zeros((3, NA))
    c_out[:, NI + L.X : NI + L.Z + 1] = np.eye(3)
    loop = control.ss(a_cl, b_r, c_out, 0, dt)
    n = result.time.size
    x0 = np.zeros(NA)
    x0[NI + L.X : NI + L.Z + 1] = START
    resp = control.forced_response(loop, T=result.time, U=np.tile(TARGET, (n, 1)).T, X0=x0)
    np.testing.assert_allclose(result.positions[:, 0], resp.outputs.T, rtol=0, atol=1e-6)


# 11. The law: hover, eq. (44), anti-windup and the clamp.


@pytest.fixture(scope="module")
def gains():
    return design_lqr_integral(QuadParams(), Q_DEFAULT, R_DEFAULT, dt=0.005, **EQ42)


def test_law_at_setpoint_gives_hover_input(gains) -> None:
    n = 5
    rng = np.random.default_rng(110)
    state = np.zeros((n, L.N_STATE))
    state[:, L.POS] = rng.uniform(-10.0, 10.0, (n, 3))
    state[:, L.PSI] = [0.0, 0.3, -2.0, np.pi, 3.0]
    setpoint = np.column_stack([state[:, L.POS], state[:, L.PSI]])
    memory = gains.initial_memory(state)
    u, mem = apply(gains, state, setpoint, memory, 0.005)
    np.testing.assert_allclose(u, np.tile([0.8 * 9.81, 0.0, 0.0, 0.0], (n, 1)), atol=1e-15)
    np.testing.assert_array_equal(mem[:, :NI], 0.0)


def _memory(gains, integrators: np.ndarray) -> np.ndarray:
    """Controller memory with the given integrator states (the rest unused here)."""
    mem = gains.initial_memory(np.zeros((integrators.shape[0], L.N_STATE)))
    mem[:, :NI] = integrators
    return mem


def _rot_z(psi: float) -> np.ndarray:
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("yaw", ["zero", "random"])
def test_law_is_eq44(gains, yaw: str) -> None:
    """At zero yaw the law is eq. (44) as printed; at yaw psi the same law acts on
    the horizontal position deviation and integrator turned into the heading frame."""
    rng = np.random.default_rng(111)
    n = 6
    dt = 0.005
    state = rng.normal(0.0, 0.2, (n, L.N_STATE))
    state[:, L.POS] = rng.uniform(-3.0, 3.0, (n, 3))
    state[:, L.PSI] = 0.0 if yaw == "zero" else rng.uniform(-2.5, 2.5, n)
    setpoint = np.column_stack([rng.uniform(-3.0, 3.0, (n, 3)), rng.uniform(-0.5, 0.5, n)])
    integ = rng.uniform(-1.0, 1.0, (n, NI))
    u, mem = apply(gains, state, setpoint, _memory(gains, integ), dt)
    x_hat = np.zeros((n, L.N_STATE))
    x_hat[:, L.POS] = setpoint[:, L.SP_X : L.SP_Z + 1]
    x_hat[:, L.PSI] = setpoint[:, L.SP_YAW]
    dev = state - x_hat
    dev[:, L.PSI] = (dev[:, L.PSI] + np.pi) % (2 * np.pi) - np.pi
    heading_integ = integ.copy()
    for i in range(n):
        rt = _rot_z(state[i, L.PSI]).T
        dev[i, L.POS] = rt @ dev[i, L.POS]
        heading_integ[i] = rt @ integ[i]
    expected = gains.u0 + heading_integ @ gains.ki.T - dev @ gains.kp.T
    np.testing.assert_allclose(u, expected, rtol=1e-12, atol=1e-12)
    # Forward Euler: the input of step k uses the integrator before the update.
    error = setpoint[:, L.SP_X : L.SP_Z + 1] - state[:, L.POS]
    np.testing.assert_allclose(mem[:, :NI], integ + dt * error, rtol=1e-14, atol=1e-15)


def test_law_wraps_yaw_error(gains) -> None:
    state = np.zeros((1, L.N_STATE))
    state[0, L.PSI] = 3.1
    setpoint = np.array([[0.0, 0.0, 0.0, -3.1]])
    u, _ = apply(gains, state, setpoint, gains.initial_memory(state), 0.005)
    dev = 6.2 - 2 * np.pi  # the short way round, -0.083 rad
    x_dev = np.zeros(L.N_STATE)
    x_dev[L.PSI] = dev
    np.testing.assert_allclose(u[0], gains.u0 - gains.kp @ x_dev, rtol=1e-9, atol=1e-12)


def test_anti_windup_holds_integrator_that_would_grow(gains) -> None:
    dt = 0.005
    state = np.zeros((1, L.N_STATE))
    state[0, L.POS] = [0.0, 0.0, 5.0]
    setpoint = np.array([[1.0, 0.5, 4.6, 0.0]])  # e = [1, 0.5, -0.4]
    memory = _memory(gains, np.array([[0.5, -0.3, 0.2]]))
    # x: memory > 0 and e > 0, held; y: memory < 0, e > 0, unwinds; z: e < 0, unwinds.
    _, held = apply(gains, state, setpoint, memory, dt, saturated=np.array([True]))
    np.testing.assert_allclose(held[0, :NI], [0.5, -0.3 + dt * 0.5, 0.2 - dt * 0.4], rtol=1e-14)
    assert held[0, 0] == memory[0, 0]
    _, free = apply(gains, state, setpoint, memory, dt, saturated=np.array([False]))
    np.testing.assert_allclose(
        free[0, :NI], [0.5 + dt, -0.3 + dt * 0.5, 0.2 - dt * 0.4], rtol=1e-14
    )


def test_anti_windup_holds_negative_integrator_with_negative_error(gains) -> None:
    state = np.zeros((1, L.N_STATE))
    setpoint = np.array([[-1.0, -1.0, -1.0, 0.0]])
    memory = _memory(gains, np.array([[-0.5, -2.0, 0.1]]))
    _, mem = apply(gains, state, setpoint, memory, 0.005, saturated=np.array([True]))
    np.testing.assert_array_equal(mem[0, :2], memory[0, :2])
    assert mem[0, 2] == pytest.approx(0.1 - 0.005)


def test_integrator_clamp(gains) -> None:
    lim = gains.integral_limit
    dt = 0.005
    state = np.zeros((1, L.N_STATE))
    setpoint = np.array([[10.0, -10.0, 0.0, 0.0]])
    memory = _memory(gains, np.array([[lim - 1e-3, -(lim - 1e-3), 0.0]]))
    _, mem = apply(gains, state, setpoint, memory, dt)
    np.testing.assert_array_equal(mem[0, :NI], [lim, -lim, 0.0])
    # Held at the limit on later steps.
    _, mem2 = apply(gains, state, setpoint, mem, dt)
    np.testing.assert_array_equal(mem2[0, :NI], [lim, -lim, 0.0])


def test_apply_leaves_memory_argument_alone(gains) -> None:
    memory = _memory(gains, np.array([[0.1, 0.2, 0.3]]))
    before = memory.copy()
    apply(gains, np.zeros((1, L.N_STATE)), np.array([[1.0, 1.0, 1.0, 0.0]]), memory, 0.005)
    np.testing.assert_array_equal(memory, before)


# 12. A continuous design under a slow zero-order hold is unstable; the discrete one is not.

# At 12.5 Hz (dt = 0.08 s) with the default weights, the sampled loop of the
# continuous gains has spectral radius ~1.96; the discrete design's is ~0.9985.
# (Searched dt = 0.005 ... 0.2: the continuous gains go unstable between 0.06 and 0.07 s.)
SLOW_DT = 0.08


def _spectral_radius(gains, dt: float) -> float:
    aa, ba = _sampled_augmented(QuadParams(), dt)
    return float(np.max(np.abs(np.linalg.eigvals(aa - ba @ _gain_matrix(gains)))))


def test_continuous_design_is_stable_in_continuous_time() -> None:
    p = QuadParams()
    g = design_lqr_integral(p, Q_DEFAULT, R_DEFAULT, **EQ42)
    a, b = linearize(p)
    aa = np.zeros((NA, NA))
    aa[:NI, NI:] = -position_output()
    aa[NI:, NI:] = a
    ba = np.zeros((NA, L.N_INPUT))
    ba[NI:] = b
    assert np.max(np.linalg.eigvals(aa - ba @ _gain_matrix(g)).real) < 0.0


def test_continuous_gains_unstable_under_slow_hold_discrete_stable() -> None:
    p = QuadParams()
    continuous = design_lqr_integral(p, Q_DEFAULT, R_DEFAULT, **EQ42)
    discrete = design_lqr_integral(p, Q_DEFAULT, R_DEFAULT, dt=SLOW_DT, **EQ42)
    assert _spectral_radius(continuous, SLOW_DT) > 1.5
    assert _spectral_radius(discrete, SLOW_DT) < 1.0
    # At the 200 Hz controller rate both are stable.
    assert _spectral_radius(continuous, 0.005) < 1.0
