"""The cascaded PID (control.pid), flown in the compiled loop against python-control.

The oracle is the cascade of the module docstring linearised at hover, built
here from its equations (not from the packed gains) as a discrete python-control
system, closed around the linear model of eqs (30), (35), (37) sampled with a
zero-order hold, and simulated with ``forced_response``. The law and the
nonlinear plant differ from it by terms of second order in the deviation from
hover (``cos``, ``atan`` and the rotations of eqs 5-6), so for a step of size s
the gap is about ``c s^2``: doubling the step quadruples it, and a gap of
first order (a wrong gain, sign or axis) would only double.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

import formflight.control.pid  # noqa: F401  (registers "pid")
from formflight.dynamics import layout as L
from formflight.dynamics.linear import linearize
from formflight.dynamics.params import QuadParams
from formflight.io.scenario import parse_scenario
from formflight.simulation.run import run

DT = 0.005
DURATION = 4.0
# Non-default gains, so the [controller.pid] table demonstrably reaches the law;
# ki_pos > 0 exercises the position integrator too.
GAINS = {
    "kp_pos": (1.8, 2.2),
    "ki_pos": (0.3, 0.2),
    "kv": (4.5, 5.5),
    "ki_vel": (0.8, 1.2),
    "k_att": 10.0,
    "k_yaw": 3.0,
    "k_rate": 35.0,
    "k_rate_yaw": 15.0,
}


def _scenario(step: float, plant: str):
    table = "\n".join(f"{k} = {list(v) if isinstance(v, tuple) else v}" for k, v in GAINS.items())
    text = f"""
schema_version = 1
name = "pid-step"
duration = {DURATION}

[simulation]
dt_physics = 0.001
dt_control = {DT}
dt_planner = 0.05
dt_log = {DT}
plant = "{plant}"

[controller]
type = "pid"

[controller.pid]
{table}

[[drones.list]]
id = "d0"
initial_position = [0.0, 0.0, 5.0]
waypoints = [{{ time = 0.0, position = [{step}, {-step}, {5.0 + step}] }}]
"""
    return parse_scenario(text, "<pid-step>")


def _linear_cascade(p: QuadParams) -> ct.StateSpace:
    """The cascade at hover as a discrete controller: inputs [x (12), r (4)], output u - u0.

    Per axis, with world velocity (vx, vy, -vz) at hover (eq. 5) and forward-Euler
    integrators xi_p (position error) and xi_v (velocity error):
    v_r = kp e_p + ki xi_p, a = kv (v_r - v) + kiv xi_v,
    theta_r = -a_x / g, phi_r = a_y / g, dT = m a_z,
    M = J k_rate (k_att (angle_r - angle) - rate), yaw with k_yaw and k_rate_yaw.
    """
    g = p.g
    n_in = L.N_STATE + 4
    gain = {k: np.array(v, float) for k, v in GAINS.items()}

    def axis(kpair):
        return np.diag([kpair[0], kpair[0], kpair[1]])

    # Rows over w = [xi_p (3), xi_v (3), x (12), r (4)].
    n = 6 + n_in
    pos = np.zeros((3, n))
    vel = np.zeros((3, n))
    ref = np.zeros((3, n))
    for c, s in enumerate((L.X, L.Y, L.Z)):
        pos[c, 6 + s] = 1.0
        ref[c, 6 + L.N_STATE + c] = 1.0
    vel[0, 6 + L.VX] = 1.0
    vel[1, 6 + L.VY] = 1.0
    vel[2, 6 + L.VZ] = -1.0
    xi_p = np.hstack([np.eye(3), np.zeros((3, n - 3))])
    xi_v = np.hstack([np.zeros((3, 3)), np.eye(3), np.zeros((3, n - 6))])
    e_p = ref - pos
    v_r = axis(gain["kp_pos"]) @ e_p + axis(gain["ki_pos"]) @ xi_p
    e_v = v_r - vel
    acc = axis(gain["kv"]) @ e_v + axis(gain["ki_vel"]) @ xi_v

    def state(s):
        row = np.zeros(n)
        row[6 + s] = 1.0
        return row

    yaw_ref = np.zeros(n)
    yaw_ref[6 + L.N_STATE + 3] = 1.0
    k_att, k_rate = gain["k_att"], gain["k_rate"]
    u = np.vstack(
        [
            p.mass * acc[2],
            p.jx * k_rate * (k_att * (acc[1] / g - state(L.PHI)) - state(L.WX)),
            p.jy * k_rate * (k_att * (-acc[0] / g - state(L.THETA)) - state(L.WY)),
            p.jz * gain["k_rate_yaw"] * (gain["k_yaw"] * (yaw_ref - state(L.PSI)) - state(L.WZ)),
        ]
    )
    errors = np.vstack([e_p, e_v])  # xi[k+1] = xi[k] + dt * errors @ w
    return ct.ss(
        np.eye(6) + DT * errors[:, :6],
        DT * errors[:, 6:],
        u[:, :6],
        u[:, 6:],
        DT,
        inputs=[f"x{i}" for i in range(L.N_STATE)] + [f"r{j}" for j in range(4)],
        outputs=[f"u{j}" for j in range(4)],
    )


def _linear_response(step: float, time: np.ndarray) -> np.ndarray:
    """python-control's positions (T, 3) for the step from hover at (0, 0, 5)."""
    p = QuadParams()
    a, b = linearize(p)
    plant_d = ct.sample_system(ct.ss(a, b, np.eye(L.N_STATE), 0), DT, "zoh")
    plant = ct.ss(
        plant_d.A, plant_d.B, plant_d.C, plant_d.D, DT,
        inputs=[f"u{j}" for j in range(4)], outputs=[f"x{i}" for i in range(L.N_STATE)],
    )  # fmt: skip
    loop = ct.interconnect(
        [plant, _linear_cascade(p)],
        inputs=[f"r{j}" for j in range(4)],
        outputs=[f"x{i}" for i in (L.X, L.Y, L.Z)],
    )
    assert np.abs(np.linalg.eigvals(loop.A)).max() < 1.0  # the oracle's loop is stable
    # Deviation from hover: the linear model is invariant to a shift of position.
    r = np.tile([[step], [-step], [step], [0.0]], (1, time.size))
    return ct.forced_response(loop, T=time, U=r).outputs.T


@pytest.mark.parametrize("plant", ["nonlinear", "linear"])
def test_pid_step_matches_python_control_to_second_order(plant: str) -> None:
    gaps = []
    for step in (0.01, 0.02):
        result = run(_scenario(step, plant))
        assert result.controller == "pid"
        flown = result.positions[:, 0] - [0.0, 0.0, 5.0]
        expected = _linear_response(step, result.time)
        # The step was flown (mostly completed), so the comparison is not trivial.
        assert np.abs(flown[-1] - [step, -step, step]).max() < 0.1 * step
        gaps.append(np.abs(flown - expected).max())
    small, double = gaps
    # Second order: the gap scales as the step squared (a first-order error
    # would scale as the step), and is far below the step itself (measured
    # 1e-3 of it for 1 cm on the nonlinear plant).
    assert 3.5 < double / small < 4.5, gaps
    assert small < 0.01 * 0.01, gaps


def test_pid_hover_input_and_memory_shape() -> None:
    # At the setpoint and at rest, the law asks the hover thrust and no moment.
    from formflight.control import apply
    from formflight.control.pid import design_pid

    p = QuadParams()
    design = design_pid(p, DT)
    x = np.zeros((2, L.N_STATE))
    x[:, L.POS] = [[1.0, 2.0, 3.0], [-1.0, 0.5, 7.0]]
    sp = np.hstack([x[:, L.POS], np.zeros((2, 1))])
    u, mem = apply(design, x, sp, design.initial_memory(x), DT)
    np.testing.assert_allclose(u, np.tile([p.hover_thrust, 0.0, 0.0, 0.0], (2, 1)), atol=1e-12)
    assert mem.shape == (2, 6) and not mem.any()
