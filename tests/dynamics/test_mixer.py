"""Rotor mixers of eqs (3) and (4), and the allocation that inverts them."""

from __future__ import annotations

import numpy as np
import pytest

from formflight.dynamics import layout as L
from formflight.dynamics.mixer import allocate, mixer_matrix
from formflight.dynamics.params import QuadParams
from formflight.simulation import run
from tests.conftest import drone, make_scenario

KINDS = ("plus", "cross")
OTHER = QuadParams(arm=0.27, k_mt=0.045, max_rotor_thrust=6.5)


def thesis_mixer(p: QuadParams, kind: str) -> np.ndarray:
    """Eq. (3) (plus) or eq. (4) (cross), typed from the thesis."""
    ell, k = p.arm, p.k_mt
    if kind == "plus":
        return np.array(
            [
                [1, 1, 1, 1],
                [0, -ell, 0, ell],
                [ell, 0, -ell, 0],
                [k, -k, k, -k],
            ],
            dtype=float,
        )
    s = np.sqrt(2) / 2 * ell
    return np.array(
        [
            [1, 1, 1, 1],
            [s, -s, -s, s],
            [s, s, -s, -s],
            [k, -k, k, -k],
        ],
        dtype=float,
    )


# 6. The mixer matrices are eqs (3) and (4).


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("params", [QuadParams(), OTHER], ids=["table1", "other"])
def test_mixer_matrix_equals_thesis(params: QuadParams, kind: str) -> None:
    np.testing.assert_allclose(mixer_matrix(params, kind), thesis_mixer(params, kind), rtol=1e-15)


def test_mixer_matrix_rejects_unknown_kind() -> None:
    with pytest.raises(ValueError, match="mixer"):
        mixer_matrix(QuadParams(), "hexa")


# 7. Allocation: round trip, saturation, rotor health.


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("params", [QuadParams(), OTHER], ids=["table1", "other"])
def test_allocation_round_trip(params: QuadParams, kind: str) -> None:
    rng = np.random.default_rng(70)
    n = 50
    t_max = params.max_rotor_thrust
    rotors = rng.uniform(0.02 * t_max, 0.98 * t_max, (n, L.N_ROTOR))
    wrench = rotors @ thesis_mixer(params, kind).T
    got_rotors, applied = allocate(params, wrench, kind)
    np.testing.assert_allclose(got_rotors, rotors, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(applied, wrench, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("kind", KINDS)
def test_allocation_clips_each_rotor(kind: str) -> None:
    p = QuadParams()
    t_max = p.max_rotor_thrust
    rng = np.random.default_rng(71)
    n = 40
    wanted = rng.uniform(-0.5 * t_max, 1.5 * t_max, (n, L.N_ROTOR))
    wrench = wanted @ thesis_mixer(p, kind).T
    rotors, applied = allocate(p, wrench, kind)
    expected = np.clip(wanted, 0.0, t_max)
    assert np.any(wanted < 0.0) and np.any(wanted > t_max)  # both limits exercised
    np.testing.assert_allclose(rotors, expected, rtol=1e-12, atol=1e-12)
    assert np.all(rotors >= 0.0) and np.all(rotors <= t_max)
    np.testing.assert_allclose(applied, expected @ thesis_mixer(p, kind).T, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("kind", KINDS)
def test_failed_rotor_gives_zero_thrust(kind: str) -> None:
    p = QuadParams()
    t_max = p.max_rotor_thrust
    rng = np.random.default_rng(72)
    n = 8
    wanted = rng.uniform(0.1 * t_max, 0.9 * t_max, (n, L.N_ROTOR))
    wrench = wanted @ thesis_mixer(p, kind).T
    health = np.ones((n, L.N_ROTOR))
    failed = np.arange(n) % L.N_ROTOR  # each drone loses a different rotor
    health[np.arange(n), failed] = 0.0
    rotors, applied = allocate(p, wrench, kind, health)
    assert np.all(rotors[np.arange(n), failed] == 0.0)
    expected = np.where(health == 0.0, 0.0, wanted)
    np.testing.assert_allclose(rotors, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(applied, rotors @ thesis_mixer(p, kind).T, rtol=1e-12, atol=1e-12)


def test_hover_allocation_splits_thrust_evenly() -> None:
    p = QuadParams()
    wrench = np.array([[p.mass * p.g, 0.0, 0.0, 0.0]])
    for kind in KINDS:
        rotors, applied = allocate(p, wrench, kind)
        np.testing.assert_allclose(rotors, p.mass * p.g / 4, rtol=1e-14)
        np.testing.assert_allclose(applied, wrench, atol=1e-14)


# In flight: the rates respond to the rotor thrusts through the arm of Table 1.


@pytest.mark.parametrize("kind", KINDS)
def test_in_flight_the_angular_acceleration_is_the_rotor_thrusts_times_the_table1_arm(
    kind: str,
) -> None:
    # A step of the step_drone fixture (1 m in x, -1 m in y, 0.5 m up), logged
    # every 5 ms control period, so the log holds every held rotor thrust.
    step = drone("a", (0.0, 0.0, 5.0), (0.1, (1.0, -1.0, 5.5)))
    extra = {"simulation": {"dt_log": 0.005, "mixer": kind}}
    res = run(make_scenario([step], duration=1.0, extra=extra))
    dt = 0.005
    p = QuadParams()  # Table 1: l = 0.2 m, Jx = Jy = 1.8e-3, Jz = 1.5e-3 kg m^2
    # Moments by eq. (3) or (4) with l = 0.2 m from the delivered rotor thrusts.
    moment = res.rotor_thrusts[:-1, 0] @ thesis_mixer(p, kind).T
    w = res.states[:, 0, L.RATE_BODY]
    wx, wy, wz = w[..., 0], w[..., 1], w[..., 2]
    # Eq. (2) with J_mp = 0 over one period of held moments: the rate change is
    # dt (M + gyroscopic cross term) / J; the cross term (products of rates
    # that barely move in 5 ms) by the trapezoid rule, error O(dt^3).
    cross_x = -0.5 * ((wy * wz)[:-1] + (wy * wz)[1:]) * (p.jz - p.jy)
    cross_y = -0.5 * ((wx * wz)[:-1] + (wx * wz)[1:]) * (p.jx - p.jz)
    expect = np.stack(
        [
            dt * (moment[:, L.MX] + cross_x) / p.jx,
            dt * (moment[:, L.MY] + cross_y) / p.jy,
            dt * moment[:, L.MZ] / p.jz,
        ],
        axis=1,
    )
    # The step commands roll and pitch moments worth measuring: rate changes
    # up to ~1 rad/s a period, so an arm off by 20 % would be off by ~0.2.
    assert np.abs(expect[:, :2]).max() > 0.5
    # What is left is the trapezoid's error on the cross term (3e-7 measured).
    np.testing.assert_allclose(np.diff(w, axis=0), expect, rtol=0, atol=1e-5)
