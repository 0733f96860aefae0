"""The plant against the thesis: hover equilibrium, eqs (1)-(6), (30), (35) and (37).

Every expectation here is written out from the thesis text (section 2), never
taken from the code under test.
"""

from __future__ import annotations

import numpy as np
import pytest

from formflight.dynamics import layout as L
from formflight.dynamics.linear import linearize
from formflight.dynamics.model import state_derivative
from formflight.dynamics.params import QuadParams

PLANTS = ("nonlinear", "linear")

# A vehicle unlike Table 1 in every field the model reads (and with the
# gyroscopic term of eq. 2 switched on).
OTHER = QuadParams(
    g=9.80665,
    arm=0.31,
    mass=1.234,
    jx=2.7e-3,
    jy=3.1e-3,
    jz=4.4e-3,
    k_mt=0.07,
    j_mp=4e-5,
    k_wt=35.0,
)


def hover_input(p: QuadParams) -> np.ndarray:
    """u0 = [m g, 0, 0, 0] of eq. (15)."""
    u0 = np.zeros(L.N_INPUT)
    u0[L.T] = p.mass * p.g
    return u0


def thesis_a(p: QuadParams) -> np.ndarray:
    """Eq. (30), typed row by row from the thesis (rows and columns in the order of eq. 7)."""
    g = p.g
    return np.array(
        [
            # vx vy  vz wx wy wz th  ph  ps x  y  z
            [0, 0, 0, 0, 0, 0, -g, 0, 0, 0, 0, 0],  # vx
            [0, 0, 0, 0, 0, 0, 0, g, 0, 0, 0, 0],  # vy
            [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0],  # vz
            [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0],  # wx
            [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0],  # wy
            [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0],  # wz
            [0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0],  # theta
            [0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0],  # phi
            [0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0],  # psi
            [1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0],  # x
            [0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0],  # y
            [0, 0, -1, 0, 0, 0, 0, 0, 0, 0, 0, 0],  # z
        ],
        dtype=float,
    )


def thesis_b(p: QuadParams) -> np.ndarray:
    """Eq. (35), typed from the thesis: the transpose of the printed 4 x 12 matrix."""
    m, jx, jy, jz = p.mass, p.jx, p.jy, p.jz
    bt = np.array(
        [
            [0, 0, -1 / m, 0, 0, 0, 0, 0, 0, 0, 0, 0],
            [0, 0, 0, 1 / jx, 0, 0, 0, 0, 0, 0, 0, 0],
            [0, 0, 0, 0, 1 / jy, 0, 0, 0, 0, 0, 0, 0],
            [0, 0, 0, 0, 0, 1 / jz, 0, 0, 0, 0, 0, 0],
        ],
        dtype=float,
    )
    return bt.T


def eq5_rotation(theta: float, phi: float, psi: float) -> np.ndarray:
    """The 3x3 matrix whose rows are the coefficients of vx, vy, vz in eq. (5)."""
    st, ct = np.sin(theta), np.cos(theta)
    sf, cf = np.sin(phi), np.cos(phi)
    ss, cs = np.sin(psi), np.cos(psi)
    return np.array(
        [
            [cs * ct, -ss * cf + cs * st * sf, ss * sf + cs * st * cf],
            [ss * ct, cs * cf + ss * st * sf, -cs * sf + ss * st * cf],
            [st, -ct * sf, -ct * cf],
        ]
    )


def thesis_nonlinear(p: QuadParams, x: np.ndarray, u: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Eqs (1), (2), (5), (6) for one drone, term by term as printed, plus R^T f / m in eq. (1)."""
    vx, vy, vz, wx, wy, wz, theta, phi, psi = x[: L.X]
    thrust, mx, my, mz = u
    g, m, jx, jy, jz = p.g, p.mass, p.jx, p.jy, p.jz
    k_wt, k_mt, j_mp = p.k_wt, p.k_mt, p.j_mp
    r = eq5_rotation(theta, phi, psi)
    wind = r.T @ f / m
    out = np.empty(L.N_STATE)
    # Eq. (1).
    out[L.VX] = -vz * wy + vy * wz - g * np.sin(theta) + wind[0]
    out[L.VY] = -vx * wz + vz * wx + g * np.cos(theta) * np.sin(phi) + wind[1]
    out[L.VZ] = -vy * wx + vx * wy + g * np.cos(theta) * np.cos(phi) - thrust / m + wind[2]
    # Eq. (2).
    out[L.WX] = (1 / jx) * (-wy * wz * (jz - jy) + mx - (k_wt / k_mt) * j_mp * mz * wy)
    out[L.WY] = (1 / jy) * (-wx * wz * (jx - jz) + my - (k_wt / k_mt) * j_mp * mz * wx)
    out[L.WZ] = mz / jz
    # Eq. (6).
    out[L.THETA] = wy * np.cos(phi) - wz * np.sin(phi)
    out[L.PHI] = wx + wy * np.sin(phi) * np.tan(theta) + wz * np.cos(phi) * np.tan(theta)
    out[L.PSI] = wy * np.sin(phi) / np.cos(theta) + wz * np.cos(phi) / np.cos(theta)
    # Eq. (5), written out rather than as r @ v.
    cs, ss = np.cos(psi), np.sin(psi)
    ct, st = np.cos(theta), np.sin(theta)
    cf, sf = np.cos(phi), np.sin(phi)
    out[L.X] = vx * cs * ct + vy * (-ss * cf + cs * st * sf) + vz * (ss * sf + cs * st * cf)
    out[L.Y] = vx * ss * ct + vy * (cs * cf + ss * st * sf) + vz * (-cs * sf + ss * st * cf)
    out[L.Z] = vx * st - vy * ct * sf - vz * ct * cf
    return out


def hover_states(positions: np.ndarray, yaws: np.ndarray) -> np.ndarray:
    """Hover states (N, 12): zero velocities, rates and tilt, the given positions and yaws."""
    x = np.zeros((len(positions), L.N_STATE))
    x[:, L.POS] = positions
    x[:, L.PSI] = yaws
    return x


# 1. Hover is an equilibrium.


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("params", [QuadParams(), OTHER], ids=["table1", "other"])
def test_hover_is_an_equilibrium(params: QuadParams, plant: str) -> None:
    rng = np.random.default_rng(1)
    n = 7
    positions = rng.uniform(-50.0, 50.0, (n, 3))
    yaws = np.array([0.0, 0.4, -1.2, np.pi / 2, 3.0, -np.pi, 7.5])
    x = hover_states(positions, yaws)
    u = np.tile(hover_input(params), (n, 1))
    xdot = state_derivative(params, x, u, plant=plant)
    assert xdot.shape == (n, L.N_STATE)
    # Zero up to the rounding of g - (m g) (1/m): a few ulp of g.
    np.testing.assert_allclose(xdot, 0.0, atol=8 * np.spacing(params.g))


# 2. The analytic A, B equal central finite differences of the nonlinear model.


def _finite_differences(p: QuadParams, x0: np.ndarray, u0: np.ndarray, h: float = 1e-6):
    a = np.empty((L.N_STATE, L.N_STATE))
    b = np.empty((L.N_STATE, L.N_INPUT))
    for j in range(L.N_STATE):
        dx = np.zeros(L.N_STATE)
        dx[j] = h
        a[:, j] = (state_derivative(p, x0 + dx, u0) - state_derivative(p, x0 - dx, u0)) / (2 * h)
    for j in range(L.N_INPUT):
        du = np.zeros(L.N_INPUT)
        du[j] = h
        b[:, j] = (state_derivative(p, x0, u0 + du) - state_derivative(p, x0, u0 - du)) / (2 * h)
    return a, b


@pytest.mark.parametrize("params", [QuadParams(), OTHER], ids=["table1", "other"])
def test_linearize_equals_finite_differences(params: QuadParams) -> None:
    x0 = np.zeros(L.N_STATE)
    x0[L.POS] = [3.0, -2.0, 7.5]  # position does not enter f, so any is a hover point
    u0 = hover_input(params)
    a_fd, b_fd = _finite_differences(params, x0, u0)
    a, b = linearize(params)
    assert a.shape == (L.N_STATE, L.N_STATE)
    assert b.shape == (L.N_STATE, L.N_INPUT)
    np.testing.assert_allclose(a, a_fd, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(b, b_fd, rtol=1e-6, atol=1e-6)


# 3. A and B equal the thesis matrices of eqs (30) and (35).


@pytest.mark.parametrize("params", [QuadParams(), OTHER], ids=["table1", "other"])
def test_linearize_equals_thesis_matrices(params: QuadParams) -> None:
    a, b = linearize(params)
    np.testing.assert_array_equal(a, thesis_a(params))
    np.testing.assert_allclose(b, thesis_b(params), rtol=1e-15, atol=0.0)


def test_thesis_b_entries_at_table1() -> None:
    # Guard the hand-typed B itself: Table 1 gives m = 0.8 kg, Jx = Jy = 1.8e-3, Jz = 1.5e-3.
    b = thesis_b(QuadParams())
    assert b[L.VZ, L.T] == pytest.approx(-1.25)
    assert b[L.WX, L.MX] == pytest.approx(1 / 1.8e-3)
    assert b[L.WY, L.MY] == pytest.approx(1 / 1.8e-3)
    assert b[L.WZ, L.MZ] == pytest.approx(1 / 1.5e-3)
    assert np.count_nonzero(b) == 4


# 4. The linear plant is eq. (37): A x + B (u - u0).


@pytest.mark.parametrize("params", [QuadParams(), OTHER], ids=["table1", "other"])
def test_linear_plant_equals_eq37(params: QuadParams) -> None:
    rng = np.random.default_rng(4)
    n = 16
    x = rng.normal(0.0, 0.1, (n, L.N_STATE))
    x[:, L.POS] += rng.uniform(-20.0, 20.0, (n, 3))  # position enters only as a state
    u = hover_input(params) + rng.normal(0.0, 0.05, (n, L.N_INPUT))
    expected = x @ thesis_a(params).T + (u - hover_input(params)) @ thesis_b(params).T
    got = state_derivative(params, x, u, plant="linear")
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_linear_plant_world_force_enters_through_hover_rotation() -> None:
    # At zero attitude the eq. (5) matrix is diag(1, 1, -1), so a world force
    # adds R(0)^T f / m to the body accelerations and nothing else.
    p = QuadParams()
    rng = np.random.default_rng(5)
    n = 5
    x = rng.normal(0.0, 0.1, (n, L.N_STATE))
    u = hover_input(p) + rng.normal(0.0, 0.05, (n, L.N_INPUT))
    f = rng.normal(0.0, 1.0, (n, 3))
    delta = state_derivative(p, x, u, force=f, plant="linear") - state_derivative(
        p, x, u, plant="linear"
    )
    expected = np.zeros((n, L.N_STATE))
    expected[:, L.VEL_BODY] = f @ eq5_rotation(0.0, 0.0, 0.0) / p.mass  # (R^T f)^T = f^T R
    np.testing.assert_allclose(delta, expected, rtol=1e-12, atol=1e-14)


# 5. The nonlinear model at a random non-trivial state equals eqs (1), (2), (5), (6).


def _random_flight(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x = np.empty((n, L.N_STATE))
    x[:, L.VEL_BODY] = rng.uniform(-3.0, 3.0, (n, 3))
    x[:, L.RATE_BODY] = rng.uniform(-2.0, 2.0, (n, 3))
    x[:, L.THETA] = rng.uniform(-0.6, 0.6, n)
    x[:, L.PHI] = rng.uniform(-0.6, 0.6, n)
    x[:, L.PSI] = rng.uniform(-np.pi, np.pi, n)
    x[:, L.POS] = rng.uniform(-10.0, 10.0, (n, 3))
    u = np.column_stack(
        [rng.uniform(2.0, 14.0, n), rng.uniform(-0.3, 0.3, (n, 2)), rng.uniform(-0.2, 0.2, n)]
    )
    f = rng.uniform(-2.0, 2.0, (n, 3))
    return x, u, f


@pytest.mark.parametrize("params", [QuadParams(), OTHER], ids=["table1", "other"])
def test_nonlinear_model_equals_thesis_equations(params: QuadParams) -> None:
    rng = np.random.default_rng(6)
    n = 12
    x, u, f = _random_flight(rng, n)
    for force in (None, f):
        got = state_derivative(params, x, u, force=force)
        f_used = np.zeros((n, 3)) if force is None else f
        expected = np.stack([thesis_nonlinear(params, x[i], u[i], f_used[i]) for i in range(n)])
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_gyroscopic_term_is_exercised() -> None:
    # With J_mp != 0 the eq. (2) term (k_wT / k_MT) J_mp M_z w changes wx_dot and wy_dot.
    rng = np.random.default_rng(7)
    x, u, _ = _random_flight(rng, 4)
    on = state_derivative(OTHER, x, u)
    off = state_derivative(OTHER.replace(j_mp=0.0), x, u)
    gyro = OTHER.k_wt / OTHER.k_mt * OTHER.j_mp
    np.testing.assert_allclose(
        on[:, L.WX] - off[:, L.WX], -gyro * u[:, L.MZ] * x[:, L.WY] / OTHER.jx, rtol=1e-9
    )
    np.testing.assert_allclose(
        on[:, L.WY] - off[:, L.WY], -gyro * u[:, L.MZ] * x[:, L.WX] / OTHER.jy, rtol=1e-9
    )
    assert np.all(np.abs(on[:, L.WX] - off[:, L.WX]) > 1e-3)


def test_per_drone_params_match_single_drone_calls() -> None:
    rng = np.random.default_rng(8)
    x, u, f = _random_flight(rng, 2)
    got = state_derivative([QuadParams(), OTHER], x, u, force=f)
    np.testing.assert_allclose(got[0], thesis_nonlinear(QuadParams(), x[0], u[0], f[0]), atol=1e-12)
    np.testing.assert_allclose(got[1], thesis_nonlinear(OTHER, x[1], u[1], f[1]), atol=1e-12)


def test_world_force_enters_as_rotated_force_over_mass() -> None:
    p = OTHER
    rng = np.random.default_rng(9)
    n = 10
    x, u, f = _random_flight(rng, n)
    delta = state_derivative(p, x, u, force=f) - state_derivative(p, x, u)
    for i in range(n):
        r = eq5_rotation(x[i, L.THETA], x[i, L.PHI], x[i, L.PSI])
        expected = np.zeros(L.N_STATE)
        expected[L.VEL_BODY] = r.T @ f[i] / p.mass
        np.testing.assert_allclose(delta[i], expected, rtol=1e-10, atol=1e-13)


def test_eq5_matrix_is_orthogonal() -> None:
    rng = np.random.default_rng(10)
    for theta, phi, psi in rng.uniform(-np.pi, np.pi, (20, 3)):
        r = eq5_rotation(theta, phi, psi)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-14)


def test_gravity_in_eq1_is_world_gravity_seen_in_body() -> None:
    # Consistency of eqs (1) and (5): the g terms of eq. (1) are R^T [0, 0, -g].
    p = QuadParams()
    rng = np.random.default_rng(11)
    x, _, _ = _random_flight(rng, 6)
    x[:, L.VEL_BODY] = 0.0
    x[:, L.RATE_BODY] = 0.0
    u = np.zeros((6, L.N_INPUT))
    got = state_derivative(p, x, u)
    for i in range(6):
        r = eq5_rotation(x[i, L.THETA], x[i, L.PHI], x[i, L.PSI])
        np.testing.assert_allclose(got[i, L.VEL_BODY], r.T @ [0.0, 0.0, -p.g], atol=1e-13)


def test_single_state_shape() -> None:
    p = QuadParams()
    x = np.zeros(L.N_STATE)
    xdot = state_derivative(p, x, np.zeros(L.N_INPUT))
    assert xdot.shape == (L.N_STATE,)
    assert xdot[L.VZ] == pytest.approx(p.g)  # free fall: body z points down
