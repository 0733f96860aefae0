"""Distance, kinetic energy, rotor power and energy against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from formflight.dynamics import layout as L
from formflight.dynamics.params import QuadParams
from formflight.metrics.energy import (
    distance_travelled,
    energy_efficiency,
    kinetic_energy,
    rotor_energy,
    rotor_power,
)

PLANT = QuadParams()


def _hover_power(q: QuadParams) -> float:
    """Four rotors at m g / 4 each: 4 (m g / 4)^1.5 / sqrt(2 rho pi r^2) [W]."""
    return 4 * (q.mass * q.g / 4) ** 1.5 / np.sqrt(2 * q.air_density * np.pi * q.rotor_radius**2)


def test_hover_energy_for_ten_seconds():
    heavy = PLANT.replace(mass=1.6, rotor_radius=0.12, air_density=1.0)
    t = np.linspace(0.0, 10.0, 1001)
    thrusts = np.empty((t.size, 2, 4))
    thrusts[:, 0] = PLANT.mass * PLANT.g / 4
    thrusts[:, 1] = heavy.mass * heavy.g / 4
    plants = (PLANT, heavy)
    np.testing.assert_allclose(rotor_power(thrusts, plants)[:, 0], _hover_power(PLANT))
    np.testing.assert_allclose(
        rotor_energy(t, thrusts, plants), [10 * _hover_power(PLANT), 10 * _hover_power(heavy)]
    )


def test_rotor_energy_is_a_left_riemann_sum():
    # Uneven sampling; thrust is held from each sample to the next, so the last one adds nothing.
    t = np.array([0.0, 0.5, 2.0, 2.25])
    thrusts = np.zeros((4, 1, 4))
    thrusts[0, 0, 0] = 1.0  # 1 N on one rotor for 0.5 s
    thrusts[2, 0, :] = 2.0  # 2 N on every rotor for 0.25 s
    thrusts[3, 0, :] = 3.0  # held after the end: not counted
    scale = np.sqrt(2 * PLANT.air_density * np.pi * PLANT.rotor_radius**2)
    want = (0.5 * 1.0 + 0.25 * 4 * 2.0**1.5) / scale
    assert rotor_energy(t, thrusts, [PLANT])[0] == pytest.approx(want)


def test_negative_thrust_draws_no_power():
    thrusts = np.array([[[-1.0, 0.0, 0.0, 0.0]]])
    assert rotor_power(thrusts, [PLANT])[0, 0] == 0.0


def test_distance_travelled_along_a_square_and_back():
    corners = np.array([[0, 0, 1], [2, 0, 1], [2, 2, 1], [0, 2, 1], [0, 0, 1]], float)
    back_and_forth = np.array([[0, 0, 0], [0, 0, 3], [0, 0, 0], [0, 0, 3], [0, 0, 0]], float)
    positions = np.stack([corners, back_and_forth], axis=1)
    np.testing.assert_allclose(distance_travelled(positions), [8.0, 12.0])


def test_kinetic_energy_closed_form():
    states = np.zeros((2, 1, L.N_STATE))
    states[1, 0, L.VEL_BODY] = [1.0, -2.0, 2.0]  # |v|^2 = 9
    states[1, 0, L.RATE_BODY] = [1.0, 2.0, 3.0]
    q = PLANT.replace(mass=0.5, jx=1e-3, jy=2e-3, jz=3e-3)
    want = 0.5 * 0.5 * 9 + 0.5 * (1e-3 * 1 + 2e-3 * 4 + 3e-3 * 9)
    np.testing.assert_allclose(kinetic_energy(states, [q])[:, 0], [0.0, want])


def test_energy_efficiency_in_metres_per_kilojoule():
    positions = np.zeros((3, 2, 3))
    positions[1:, 0] = [3.0, 4.0, 0.0]  # 5 m away
    positions[1, 1] = [0.0, 0.0, 7.0]  # back home at the end
    got = energy_efficiency(positions, np.array([2500.0, 1000.0]))
    np.testing.assert_allclose(got, [5.0 / 2.5, 0.0])
    assert np.isnan(energy_efficiency(positions, np.array([0.0, 1.0]))[0])
