"""Controller settings that give no controller, or an unstable one, are one clear refusal.

The LQR-I loop is checked at the controller period: its sampled closed loop
must have spectral radius below ``1 - STABILITY_MARGIN``. The oracles here are
python-control (``dlqr``/``lqr`` for gains, ``c2d`` and ``poles`` for the
sampled loop), never our own matrices.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import control
import numpy as np
import pytest
from scipy.signal import cont2discrete, tf2ss

from formflight.control.laws import apply
from formflight.control.lqr import (
    STABILITY_MARGIN,
    LQRIntegralGains,
    check_closed_loop,
    design_lqr_integral,
)
from formflight.control.smc import attitude_reference, design_smc_pd
from formflight.dynamics import layout as L
from formflight.dynamics.linear import linearize, position_output
from formflight.dynamics.params import QuadParams
from formflight.errors import ControllerDesignError, FormflightError
from formflight.io.controller import check_controller, design_controller
from formflight.io.scenario import parse_scenario
from formflight.io.schema import ControllerSpec, LQRSpec
from formflight.simulation import run
from tests.conftest import Tables, make_scenario, scenario_text
from tests.processes import formflight

NI = 3
NA = NI + L.N_STATE
DT = 0.005  # the controller period of scenario_text
P = QuadParams()
DEFAULT = LQRSpec()
DRONE = """
[[drones.list]]
id = "a"
initial_position = [0.0, 0.0, 5.0]
waypoints = [{ time = 0.1, position = [0.5, -0.5, 5.2] }]
"""


def _lqr_table(design: str = "discrete", **entries: tuple[int, float]) -> Tables:
    """``{"lqr": ...}``, a ``[controller.lqr]`` table: the defaults with some entries changed.

    ``entries`` maps a key to ``(index, value)``, or to ``(-1, value)`` for
    every entry of that key.
    """
    lists = {
        "q_integral": list(DEFAULT.q_integral),
        "q_state": list(DEFAULT.q_state),
        "r": list(DEFAULT.r),
    }
    for key, (i, v) in entries.items():
        if i < 0:
            lists[key] = [v] * len(lists[key])
        else:
            lists[key][i] = v
    floats = {k: [float(x) for x in v] for k, v in lists.items()}
    return {"lqr": {"design": design, **floats}}


def _scenario(table: Tables, controller: str = "lqr"):
    """A valid scenario given the controller table without the load-time design check
    (which would refuse it first: see the test of loading below)."""
    sc = make_scenario(DRONE, source="s.toml", duration=0.5)
    spec = ControllerSpec.model_validate({"type": controller, **table})
    return dataclasses.replace(sc, controller=spec)


def test_loading_a_file_with_an_unsolvable_table_is_refused_naming_the_file() -> None:
    unsolvable = {"controller": _lqr_table("discrete", r=(0, 1e20))}
    text = scenario_text(DRONE, duration=0.5, extra=unsolvable)
    with pytest.raises(ControllerDesignError) as err:
        parse_scenario(text, "s.toml")
    assert _one_line(err.value).startswith("s.toml: controller.lqr: the Riccati equation")
    case = (
        scenario_text(DRONE, duration=0.5)
        + "[cases.heavy.controller.lqr]\nr = [1e20, 1.0, 1.0, 1.0]\n"
    )
    with pytest.raises(ControllerDesignError) as err:
        parse_scenario(case, "s.toml")
    assert _one_line(err.value).startswith("s.toml: cases.heavy: controller.lqr: ")


def _weights(design: str, entries: dict) -> tuple[np.ndarray, np.ndarray]:
    """The Q (15,) and R (4,) diagonals a ``_lqr_table`` holds."""
    sc = _scenario(_lqr_table(design, **entries))
    lqr = sc.controller.lqr
    return np.array([*lqr.q_integral, *lqr.q_state]), np.array(lqr.r)


# Independent of formflight's matrices: python-control's ZOH of the analytic
# model, and the forward-Euler integrator xi+ = xi - dt C x that the law runs.


def _oracle_sampled(dt: float) -> tuple[np.ndarray, np.ndarray]:
    a, b = linearize(P)
    sysd = control.c2d(control.ss(a, b, np.eye(L.N_STATE), 0), dt, "zoh")
    aa = np.eye(NA)
    aa[:NI, NI:] = -dt * position_output()
    aa[NI:, NI:] = np.asarray(sysd.A)
    ba = np.zeros((NA, L.N_INPUT))
    ba[NI:] = np.asarray(sysd.B)
    return aa, ba


def _oracle_continuous() -> tuple[np.ndarray, np.ndarray]:
    a, b = linearize(P)
    aa = np.zeros((NA, NA))
    aa[:NI, NI:] = -position_output()
    aa[NI:, NI:] = a
    ba = np.zeros((NA, L.N_INPUT))
    ba[NI:] = b
    return aa, ba


def _oracle_gain(design: str, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """K on ``[xi, x]`` (u - u0 = -K xa) from python-control."""
    if design == "discrete":
        k, _, _ = control.dlqr(*_oracle_sampled(DT), np.diag(q), np.diag(r))
    else:
        k, _, _ = control.lqr(*_oracle_continuous(), np.diag(q), np.diag(r))
    return np.asarray(k)


def _oracle_radius(k: np.ndarray, dt: float = DT) -> float:
    """Spectral radius of the loop with gain k, sampled at dt, from python-control's poles."""
    aa, ba = _oracle_sampled(dt)
    return float(
        np.max(np.abs(control.ss(aa - ba @ k, np.zeros((NA, 1)), np.eye(NA), 0, dt).poles()))
    )


def _gains_from(k: np.ndarray, integral_error: str = "setpoint") -> LQRIntegralGains:
    """Wrap a gain from the oracle as our gains object (no reference model)."""
    z = np.zeros((L.N_STATE, L.N_STATE))
    return LQRIntegralGains(
        kp=k[:, NI:], ki=-k[:, :NI], u0=np.array([P.hover_thrust, 0, 0, 0]), dt=DT,
        integral_limit=5.0, integral_error=integral_error, model_a=z, model_bk=z,
    )  # fmt: skip


def _one_line(exc: BaseException) -> str:
    text = str(exc)
    assert "\n" not in text
    return text


# 1. Weights with no stabilising Riccati solution (the solvers raise).

UNSOLVABLE = {
    "r0-1e20": ("discrete", {"r": (0, 1e20)}, ["r[0] = 1e+20"]),
    "r3-1e300": ("discrete", {"r": (3, 1e300)}, ["r[3] = 1e+300"]),
    "yaw-zero": ("discrete", {"q_state": (8, 0.0)}, ["zero weights: q_state[8]"]),
    "integral-zero": ("discrete", {"q_integral": (-1, 0.0)}, ["q_integral[0], q_integral[1]"]),
    "x-1e300": ("discrete", {"q_state": (9, 1e300)}, ["q_state[9] = 1e+300"]),
    "continuous-r0-1e20": ("continuous", {"r": (0, 1e20)}, ["r[0] = 1e+20"]),
    "continuous-r0-1e-300": ("continuous", {"r": (0, 1e-300)}, ["r[0] = 1e-300"]),
}


@pytest.mark.parametrize("case", UNSOLVABLE, ids=list(UNSOLVABLE))
def test_weights_without_a_riccati_solution_are_refused_naming_the_key(case: str) -> None:
    design, entries, words = UNSOLVABLE[case]
    sc = _scenario(_lqr_table(design, **entries))
    with pytest.raises(ControllerDesignError) as err:
        check_controller(sc)
    text = _one_line(err.value)
    assert text.startswith("s.toml: controller.lqr: the Riccati equation has no stabilising")
    for w in words:
        assert w in text
    assert isinstance(err.value, ValueError)
    # The same design inside the simulator's entry point: refused before any step.
    with pytest.raises(ControllerDesignError):
        run(sc)


# 1b. Weights on the edge of solvability: the Riccati solver either fails or
#     returns a loop with a mode within 1e-8 of |z| = 1, depending on the last
#     bits of the CPU's BLAS (an AMD EPYC and an Intel machine, both with
#     OpenBLAS 0.3.31, disagree on each of these). Either way the design is
#     refused, with the key and the advice on the weights' spread.

BORDERLINE = {
    "vx-1e20": ("discrete", {"q_state": (0, 1e20)}, ["q_state[0] = 1e+20"]),
    "theta-1e20": ("discrete", {"q_state": (6, 1e20)}, ["q_state[6] = 1e+20"]),
    "yaw-denormal": ("discrete", {"q_state": (8, 5e-324)}, ["over 1e308 times q_state[8]"]),
}
REFUSAL_REASONS = (
    "s.toml: controller.lqr: the Riccati equation has no stabilising",
    "s.toml: controller.lqr: the closed loop sampled at 0.005 s is not stable",
)


@pytest.mark.parametrize("case", BORDERLINE, ids=list(BORDERLINE))
def test_weights_on_the_edge_of_solvability_are_refused_for_one_of_the_two_reasons(
    case: str,
) -> None:
    design, entries, words = BORDERLINE[case]
    sc = _scenario(_lqr_table(design, **entries))
    with pytest.raises(ControllerDesignError) as err:
        check_controller(sc)
    text = _one_line(err.value)
    assert text.startswith(REFUSAL_REASONS)
    for w in [*words, "keep the weights within about 1e+12 of each other"]:
        assert w in text


# 2. Weights whose design solves but whose loop at the controller period does
#    not decay: python-control's gains for the same weights give the same verdict.

UNSTABLE = {
    "x-1e20": ("discrete", {"q_state": (9, 1e20)}, ["q_state[9] = 1e+20"]),
    "yaw-1e-20": ("discrete", {"q_state": (8, 1e-20)}, ["mostly psi", "q_state[8] = 1e-20"]),
    "integral-1e-20": ("discrete", {"q_integral": (-1, 1e-20)}, ["q_integral[", "= 1e-20"]),
    "continuous-integral-zero": ("continuous", {"q_integral": (-1, 0.0)}, ["q_integral[0] = 0"]),
    "continuous-yaw-zero": ("continuous", {"q_state": (8, 0.0)}, ["mostly psi", "q_state[8] = 0"]),
    "continuous-x-1e20": ("continuous", {"q_state": (9, 1e20)}, ["q_state[9] = 1e+20"]),
    "continuous-r0-1e-10": ("continuous", {"r": (0, 1e-10)}, ["r[0] = 1e-10"]),
}


@pytest.mark.parametrize("case", UNSTABLE, ids=list(UNSTABLE))
def test_designs_unstable_at_the_controller_period_are_refused(case: str) -> None:
    design, entries, words = UNSTABLE[case]
    sc = _scenario(_lqr_table(design, **entries))
    with pytest.raises(ControllerDesignError) as err:
        design_controller(sc.controller, sc.model, DT, source="s.toml")
    text = _one_line(err.value)
    assert text.startswith("s.toml: controller.lqr: the closed loop sampled at 0.005 s")
    assert "is not stable" in text
    for w in words:
        assert w in text


@pytest.mark.parametrize("case", [c for c in UNSTABLE if "denormal" not in c], ids=lambda c: c)
def test_refused_designs_are_unstable_by_python_control(case: str) -> None:
    design, entries, _ = UNSTABLE[case]
    q, r = _weights(design, entries)
    try:
        k = _oracle_gain(design, q, r)
    except Exception:  # python-control finds no solution either: nothing to compare
        pytest.fail(f"python-control gives no gain for {case}; pick another case")
    assert _oracle_radius(k) >= 1.0 - STABILITY_MARGIN


# 3. Stable, odd weights are accepted and match python-control.

ODD = {
    "all-state-1e-6": ("discrete", {"q_state": (-1, 1e-6)}),
    "continuous-all-state-1e-6": ("continuous", {"q_state": (-1, 1e-6)}),
    "thrust-1e15": ("discrete", {"r": (0, 1e15)}),
    "yaw-1e-8": ("discrete", {"q_state": (8, 1e-8)}),
    "x-1e8": ("discrete", {"q_state": (9, 1e8)}),
}


@pytest.mark.parametrize("case", ODD, ids=list(ODD))
def test_stable_odd_weights_are_accepted_and_match_python_control(case: str) -> None:
    design, entries = ODD[case]
    sc = _scenario(_lqr_table(design, **entries))
    check_controller(sc)
    gains = design_controller(sc.controller, sc.model, DT)
    q, r = _weights(design, entries)
    k = _oracle_gain(design, q, r)
    np.testing.assert_allclose(gains.kp, k[:, NI:], rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(gains.ki, -k[:, :NI], rtol=1e-6, atol=1e-8)
    assert _oracle_radius(k) < 1.0 - STABILITY_MARGIN


# 4. The check itself, against python-control's poles of the same gains.


def test_check_agrees_with_python_control_poles_either_side_of_the_margin() -> None:
    # The yaw weight sets how close the slowest mode comes to the unit circle:
    # 1 - |z| ~ 1.6e-6, 1.6e-8 (just outside the margin of 1.5e-8) and 1.6e-12.
    verdicts = []
    for yaw in (1e-8, 1e-12, 1e-20):
        q, r = _weights("discrete", {"q_state": (8, yaw)})
        k = _oracle_gain("discrete", q, r)
        stable = _oracle_radius(k) < 1.0 - STABILITY_MARGIN
        try:
            check_closed_loop(P, _gains_from(k), DT)
            verdicts.append((stable, True))
        except ControllerDesignError:
            verdicts.append((stable, False))
    assert verdicts == [(True, True), (True, True), (False, False)]


def test_continuous_gains_under_a_slow_hold_are_refused_at_that_period_only() -> None:
    # python-control's continuous gains for the default weights: stable at
    # 200 Hz, unstable held at 12.5 Hz (spectral radius ~2, tests/control/test_lqr.py).
    q, r = _weights("continuous", {})
    k = _oracle_gain("continuous", q, r)
    assert _oracle_radius(k, 0.005) < 1.0 - STABILITY_MARGIN
    assert _oracle_radius(k, 0.08) > 1.0
    check_closed_loop(P, _gains_from(k), 0.005)
    with pytest.raises(ControllerDesignError, match="sampled at 0.08 s is not stable"):
        check_closed_loop(P, _gains_from(k), 0.08)
    # And the continuous loop itself is stable, so the continuous check passes.
    check_closed_loop(P, _gains_from(k), None)


def test_reference_model_loop_is_checked_too() -> None:
    # A gain that stabilises the loop with its integrator but whose K_p alone
    # does not: the reference model (A_d - B_d K_p) runs inside the controller.
    q, r = _weights("discrete", {})
    k = _oracle_gain("discrete", q, r)
    gains = _gains_from(k, "reference_model")
    a, b = linearize(P)
    sysd = control.c2d(control.ss(a, b, np.eye(L.N_STATE), 0), DT, "zoh")
    ad, bd = np.asarray(sysd.A), np.asarray(sysd.B)
    flipped = -gains.kp  # positive feedback: the model runs away
    bad = LQRIntegralGains(
        kp=gains.kp, ki=gains.ki, u0=gains.u0, dt=DT, integral_limit=5.0,
        integral_error="reference_model", model_a=ad, model_bk=bd @ flipped,
    )  # fmt: skip
    assert np.max(np.abs(np.linalg.eigvals(ad - bd @ flipped))) > 1.0
    with pytest.raises(ControllerDesignError, match="reference model"):
        check_closed_loop(P, bad, DT)
    good = LQRIntegralGains(
        kp=gains.kp, ki=gains.ki, u0=gains.u0, dt=DT, integral_limit=5.0,
        integral_error="reference_model", model_a=ad, model_bk=bd @ gains.kp,
    )  # fmt: skip
    check_closed_loop(P, good, DT)


def test_library_design_names_weights_by_position() -> None:
    q = np.concatenate([DEFAULT.q_integral, DEFAULT.q_state])
    with pytest.raises(ControllerDesignError, match=r"r\[0\] = 1e\+20"):
        design_lqr_integral(P, q, np.array([1e20, 300.0, 300.0, 300.0]), DT)
    with pytest.raises(ControllerDesignError, match=r"q\[3\] = nan"):
        design_lqr_integral(P, np.where(np.arange(NA) == 3, np.nan, q), np.array(DEFAULT.r), DT)


# 5. SMC-PD: bad gains name their key; extreme valid ones run or are refused.


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"c": (3.0, -1.0, 10.0, 5.0)}, "c[1]"),
        ({"k": (8.0, 80.0, 80.0, math.inf)}, "k[3]"),
        ({"beta": (0.25, 0.0, 1.0, 1.0)}, "beta[1]"),
        ({"kp": 0.0}, "kp"),
        ({"kd": math.nan}, "kd"),
        ({"max_tilt": 2.0}, "max_tilt"),
        ({"lead_zero": 5.0, "lead_pole": 2.0}, "lead_zero"),
        ({"lead_pole": math.inf}, "lead_pole"),
    ],
)
def test_smc_design_refuses_out_of_range_gains_naming_the_key(kwargs: dict, key: str) -> None:
    with pytest.raises(ControllerDesignError) as err:
        design_smc_pd(P, DT, **kwargs)
    assert _one_line(err.value).startswith(f"{key}: ")


def test_smc_subnormal_boundary_layer_is_refused_from_the_file() -> None:
    sc = _scenario({"smc": {"beta": [5e-324, 1.0, 1.0, 1.0]}}, "smc")
    with pytest.raises(ControllerDesignError) as err:
        check_controller(sc)
    assert _one_line(err.value).startswith("s.toml: controller.smc.beta[0]: ")


@pytest.mark.parametrize(
    "table",
    [
        "kp = 1e300",
        "kd = 1e300",
        "lead_pole = 1e300",
        "lead_zero = 5e-324",
        "c = [5e-324, 5e-324, 5e-324, 5e-324]",
        "c = [1e300, 10.0, 10.0, 5.0]",
        "k = [1e300, 1e300, 1e300, 1e300]",
        "beta = [1e300, 1e300, 1e300, 1e300]",
    ],
)
def test_extreme_valid_smc_gains_run_finite_or_are_refused_in_one_line(table: str) -> None:
    sc = _scenario({"smc": tomllib.loads(table)}, "smc")
    try:
        check_controller(sc, ("smc",))
        result = run(sc)
    except FormflightError as exc:
        _one_line(exc)
        return
    assert np.all(np.isfinite(result.states))
    assert np.all(np.isfinite(result.inputs))


def test_huge_kp_tilts_toward_the_error_at_the_limit() -> None:
    # The limiter keeps the direction of the demanded acceleration; with
    # kp = 1e300 its square overflowed and the direction was lost.
    max_tilt = 0.35
    gains = design_smc_pd(P, DT, kp=1e300, max_tilt=max_tilt, lead=False).packed()
    x = np.zeros(L.N_STATE)
    sp = np.array([3.0, 4.0, 0.0, 0.0])  # error (3, 4) m at zero yaw
    theta_r, phi_r, _, _ = attitude_reference(gains, x, sp, np.zeros(2))
    a = P.g * math.tan(max_tilt) * np.array([3.0, 4.0]) / 5.0
    theta = math.atan(-a[0] / P.g)
    assert theta_r == pytest.approx(theta, rel=1e-12)
    assert phi_r == pytest.approx(math.atan(a[1] * math.cos(theta) / P.g), rel=1e-12)


@pytest.mark.parametrize(("zero", "pole"), [(5e-10, 1e-9), (4.0, 8.0), (1.0, 1e5)])
def test_lead_discretisation_matches_scipy_for_slow_and_fast_poles(
    zero: float, pole: float
) -> None:
    gains = design_smc_pd(P, DT, lead_zero=zero, lead_pole=pole)
    ad, bd, cd, dd, _ = cont2discrete(tf2ss([1.0, zero], [1.0, pole]), DT, method="zoh")
    # scipy's realisation may scale the state: compare the invariants A and C B.
    a_d, b_d, c_d, d_d = gains.lead_discrete()
    assert a_d == pytest.approx(ad[0, 0], rel=1e-12)
    assert c_d * b_d == pytest.approx((cd @ bd)[0, 0], rel=1e-9)
    assert d_d == pytest.approx(dd[0, 0], rel=1e-12)


def test_apply_refuses_arrays_of_the_wrong_shape() -> None:
    gains = design_smc_pd(P, DT)
    state = np.zeros((2, L.N_STATE))
    mem = gains.initial_memory(state)
    with pytest.raises(ValueError, match="setpoint"):
        apply(gains, state, np.zeros((2, 3)), mem, DT)
    with pytest.raises(ValueError, match="saturated"):
        apply(gains, state, np.zeros((2, 4)), mem, DT, saturated=np.zeros(3, bool))


# 6. The command line: one line on stderr, exit 2, no traceback.


def test_cli_run_refuses_an_unsolvable_design_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    unsolvable = {"controller": _lqr_table(r=(0, 1e20))}
    path.write_text(scenario_text(DRONE, duration=0.5, extra=unsolvable))
    out = tmp_path / "out"
    res = formflight("run", str(path), "--out", str(out))
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert "controller.lqr: the Riccati equation has no stabilising solution" in lines[0]
    assert "r[0] = 1e+20" in lines[0]
    assert not out.exists()
