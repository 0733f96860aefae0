"""summarize on a small hand-built SimResult, checked against independent expectations."""

from __future__ import annotations

import dataclasses
import json

import control
import numpy as np
import pytest

from formflight.dynamics import layout as L
from formflight.dynamics.params import QuadParams
from formflight.metrics.summary import summarize
from formflight.result import DIVERGED, FLYING, LANDED, SimResult

PLANT = QuadParams()
HOVER_POWER = (
    4
    * (PLANT.mass * PLANT.g / 4) ** 1.5
    / np.sqrt(2 * PLANT.air_density * np.pi * PLANT.rotor_radius**2)
)
T = np.linspace(0.0, 10.0, 201)
ZETA, WN, TAU = 0.3, 2.0, 0.8

DRONE_KEYS = {
    "id", "status", "settling_time_s", "rise_time_s", "overshoot_pct", "rms_error_m",
    "final_error_m", "distance_m", "mean_kinetic_energy_j", "max_kinetic_energy_j",
    "rotor_energy_j", "energy_efficiency_m_per_kj", "touchdown_speed_mps",
}  # fmt: skip
SWARM_KEYS = {
    "n_drones", "settling_time_s", "mean_settling_time_s", "max_overshoot_pct", "rms_error_m",
    "max_final_error_m", "min_separation_m", "collisions", "collision_distance_m", "distance_m",
    "rotor_energy_j", "energy_efficiency_m_per_kj", "mean_kinetic_energy_j", "landed", "crashed",
}  # fmt: skip


def _x0(t):
    """Drone a: x steps 0 -> 1 m at t = 1 s, second-order response."""
    s = np.maximum(t - 1.0, 0.0)
    wd = WN * np.sqrt(1 - ZETA**2)
    y = 1 - np.exp(-ZETA * WN * s) / np.sqrt(1 - ZETA**2) * np.sin(wd * s + np.arccos(ZETA))
    return np.where(t >= 1.0, y, 0.0)


def _z2(t):
    """Drone c: climbs from 0 to its constant 1 m setpoint, first-order response."""
    return 1 - np.exp(-t / TAU)


def _result() -> SimResult:
    n_t = T.size
    states = np.zeros((n_t, 3, L.N_STATE))
    setpoints = np.zeros((n_t, 3, L.N_SETPOINT))
    # a: steps in x at 1 m altitude; b: hovers 0.5 m beside a's start; c: far off, climbing.
    states[:, 0, L.X], states[:, 0, L.Z] = _x0(T), 1.0
    setpoints[:, 0, L.SP_X], setpoints[:, 0, L.SP_Z] = np.where(T >= 1.0, 1.0, 0.0), 1.0
    states[:, 1, L.Y], states[:, 1, L.Z] = 0.5, 1.0
    setpoints[:, 1, L.SP_Y], setpoints[:, 1, L.SP_Z] = 0.5, 1.0
    states[:, 2, L.X], states[:, 2, L.Y], states[:, 2, L.Z] = 5.0, 5.0, _z2(T)
    setpoints[:, 2, L.SP_X], setpoints[:, 2, L.SP_Y], setpoints[:, 2, L.SP_Z] = 5.0, 5.0, 1.0
    states[:, 0, L.VX] = 0.2
    states[:, 2, L.WZ] = 1.0
    rotors = np.zeros((n_t, 3, 4))
    rotors[:, :2] = PLANT.mass * PLANT.g / 4  # a and b hover; c's rotors are off
    return SimResult(
        time=T,
        states=states,
        setpoints=setpoints,
        inputs=np.zeros((n_t, 3, 4)),
        rotor_thrusts=rotors,
        drone_ids=("a", "b", "c"),
        plant=(PLANT, PLANT, PLANT),
        status=np.array([FLYING, LANDED, DIVERGED]),
        touchdown_time=np.array([np.nan, 9.0, np.nan]),
        touchdown_speed=np.array([np.nan, 0.3, np.nan]),
        events=(),
        scenario_name="synthetic",
        scenario_text="",
        controller="none",
        seed=0,
        settling_band=0.02,
        version="test",
    )


def _step_info(y, t, yfinal):
    return control.step_info(y, T=t, yfinal=yfinal, SettlingTimeThreshold=0.02)


def test_per_drone_metrics():
    a, b, c = summarize(_result()).drones
    k = int(np.argmax(T >= 1.0))
    info_a = _step_info(_x0(T[k:]), T[k:] - T[k], 1.0)
    info_c = _step_info(_z2(T), T, 1.0)
    assert (a.id, a.status, b.status, c.status) == ("a", "flying", "landed", "diverged")
    assert a.settling_time_s == pytest.approx(info_a["SettlingTime"])
    assert a.rise_time_s == pytest.approx(info_a["RiseTime"])
    assert a.overshoot_pct == pytest.approx(info_a["Overshoot"])
    assert c.settling_time_s == pytest.approx(info_c["SettlingTime"])
    assert c.overshoot_pct == 0.0
    assert np.isnan(b.settling_time_s) and np.isnan(b.overshoot_pct)

    err_a = np.abs(_x0(T) - np.where(T >= 1.0, 1.0, 0.0))
    assert a.rms_error_m == pytest.approx(np.sqrt(np.mean(err_a**2)))
    assert a.final_error_m == pytest.approx(err_a[-1])
    assert b.rms_error_m == 0.0
    assert c.final_error_m == pytest.approx(np.exp(-10.0 / TAU))

    assert a.distance_m == pytest.approx(np.abs(np.diff(_x0(T))).sum())
    assert c.distance_m == pytest.approx(_z2(T[-1]))
    assert a.mean_kinetic_energy_j == pytest.approx(0.5 * PLANT.mass * 0.2**2)
    assert c.max_kinetic_energy_j == pytest.approx(0.5 * PLANT.jz)
    assert a.rotor_energy_j == pytest.approx(10 * HOVER_POWER)
    assert c.rotor_energy_j == 0.0
    assert a.energy_efficiency_m_per_kj == pytest.approx(_x0(T[-1]) / (10 * HOVER_POWER) * 1e3)
    assert b.energy_efficiency_m_per_kj == 0.0
    assert np.isnan(c.energy_efficiency_m_per_kj)
    assert b.touchdown_speed_mps == 0.3 and np.isnan(a.touchdown_speed_mps)


def test_swarm_metrics():
    swarm = summarize(_result()).swarm
    k = int(np.argmax(T >= 1.0))
    ts_a = _step_info(_x0(T[k:]), T[k:] - T[k], 1.0)["SettlingTime"]
    ts_c = _step_info(_z2(T), T, 1.0)["SettlingTime"]
    assert swarm.n_drones == 3
    # a steps at 1 s, c at 0 s: the swarm settles when the later of the two does.
    assert swarm.settling_time_s == pytest.approx(max(1.0 + ts_a, ts_c))
    assert swarm.mean_settling_time_s == pytest.approx((ts_a + ts_c) / 2)
    assert swarm.max_overshoot_pct == pytest.approx(
        _step_info(_x0(T[k:]), T[k:] - T[k], 1.0)["Overshoot"]
    )
    err = np.stack([np.abs(_x0(T) - np.where(T >= 1.0, 1.0, 0.0)), np.zeros_like(T), 1.0 - _z2(T)])
    assert swarm.rms_error_m == pytest.approx(np.sqrt(np.mean(err**2)))
    assert swarm.max_final_error_m == pytest.approx(err[:, -1].max())
    assert swarm.min_separation_m == pytest.approx(0.5)
    # a and b start 0.5 m apart, inside the default 2 x 0.3 m, and part once.
    assert swarm.collision_distance_m == pytest.approx(0.6)
    assert swarm.collisions == 1
    assert summarize(_result(), collision_distance=0.4).swarm.collisions == 0
    assert swarm.rotor_energy_j == pytest.approx(20 * HOVER_POWER)
    assert swarm.energy_efficiency_m_per_kj == pytest.approx(
        (_x0(T[-1]) + _z2(T[-1])) / (20 * HOVER_POWER) * 1e3
    )
    assert swarm.mean_kinetic_energy_j == pytest.approx(
        (0.5 * PLANT.mass * 0.2**2 + 0.5 * PLANT.jz) / 3
    )
    assert (swarm.landed, swarm.crashed) == (1, 1)


def test_never_settled_drone_makes_swarm_settling_nan():
    result = _result()
    states = result.states.copy()
    states[-1, 0, L.X] = 0.5  # a ends outside its band
    swarm = summarize(dataclasses.replace(result, states=states)).swarm
    assert np.isnan(swarm.settling_time_s) and np.isnan(swarm.mean_settling_time_s)


def test_to_dict_is_json_ready():
    d = summarize(_result()).to_dict()
    text = json.dumps(d, allow_nan=False)
    assert json.loads(text) == d
    assert set(d["swarm"]) == SWARM_KEYS
    assert all(set(drone) == DRONE_KEYS for drone in d["drones"])
    a, b, c = d["drones"]
    assert a["touchdown_speed_mps"] is None and b["touchdown_speed_mps"] == 0.3
    assert b["settling_time_s"] is None and c["energy_efficiency_m_per_kj"] is None
    assert d["swarm"]["collisions"] == 1 and isinstance(d["swarm"]["collisions"], int)


def test_the_scenarios_collision_distance_is_used() -> None:
    from formflight.simulation import run
    from tests.conftest import drone, make_scenario

    drones = [drone("a", (0.0, 0.0, 5.0)), drone("b", (3.0, 0.0, 5.0))]
    default = summarize(run(make_scenario(drones, duration=0.5))).swarm
    wide = summarize(run(make_scenario(drones, duration=0.5, extra=WIDE))).swarm
    # Hovering 3 m apart: no collision at twice the 0.3 m radius, one at 5 m.
    assert (default.collision_distance_m, default.collisions) == (0.6, 0)
    assert (wide.collision_distance_m, wide.collisions) == (5.0, 1)


WIDE = {"metrics": {"collision_distance": 5.0}}
