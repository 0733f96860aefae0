"""The simulator against closed forms, single runs and itself."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formflight.dynamics import layout as L
from formflight.errors import DivergenceError
from formflight.result import CRASHED, FLYING, LANDED
from formflight.simulation import run
from tests.conftest import Tables, drone, make_scenario

G = 9.81


def _drone(
    name: str, pos: tuple[float, float, float], goal: tuple[float, float, float], **keys: object
) -> list[Tables]:
    return [drone(name, pos, (0.3, goal), **keys)]


THREE = (
    _drone("a", (0.0, 0.0, 5.0), (1.0, 0.5, 6.0))
    + _drone("b", (5.0, 0.0, 3.0), (4.0, -1.0, 3.0))
    + _drone("c", (0.0, 5.0, 4.0), (0.0, 5.0, 2.5), plant={"mass": 1.1})
)
# The controller and the log at the physics step, 1 ms.
FINE = {"dt_control": 0.001, "dt_log": 0.001}


def _eq5_world_velocity(states: np.ndarray) -> np.ndarray:
    """World velocity (..., 3) of states (..., 12) by eq. (5) of the thesis, typed out here."""
    vx, vy, vz = states[..., L.VX], states[..., L.VY], states[..., L.VZ]
    th, ph, ps = states[..., L.THETA], states[..., L.PHI], states[..., L.PSI]
    sth, cth, sph, cph = np.sin(th), np.cos(th), np.sin(ph), np.cos(ph)
    sps, cps = np.sin(ps), np.cos(ps)
    x = vx * cps * cth + vy * (-sps * cph + cps * sth * sph) + vz * (sps * sph + cps * sth * cph)
    y = vx * sps * cth + vy * (cps * cph + sps * sth * sph) + vz * (-cps * sph + sps * sth * cph)
    z = vx * sth - vy * cth * sph - vz * cth * cph
    return np.stack([x, y, z], axis=-1)


def _velocity_by_extrapolation(t: np.ndarray, p: np.ndarray, at: float) -> np.ndarray:
    """Velocity (3,) at time ``at`` from the cubic through four samples of position p (4, 3).

    Its error is about h^3 |p^(4)| / 4 for samples h apart.
    """
    return np.array([np.polyval(np.polyder(np.polyfit(t - at, p[:, c], 3)), 0.0) for c in range(3)])


def _all_rotors_fail(drone: str, time: float) -> list[Tables]:
    return _rotor_failures(drone, time, (1, 2, 3, 4))


def test_batch_equals_single_runs() -> None:
    batch = run(make_scenario(THREE, duration=1.5))
    for i, one in enumerate(THREE):
        single = run(make_scenario([one], duration=1.5))
        np.testing.assert_array_equal(single.states[:, 0], batch.states[:, i])
        np.testing.assert_array_equal(single.inputs[:, 0], batch.inputs[:, i])


def test_same_seed_same_numbers_other_seed_other_numbers() -> None:
    extra = {
        "sensor_noise": {"position": 0.01, "attitude": 0.002},
        "mismatch": {"mass_scale": [0.8, 1.3]},
    }
    a = run(make_scenario(THREE, duration=1.0, seed=7, extra=extra))
    b = run(make_scenario(THREE, duration=1.0, seed=7, extra=extra))
    c = run(make_scenario(THREE, duration=1.0, seed=8, extra=extra))
    np.testing.assert_array_equal(a.states, b.states)
    assert [p.mass for p in a.plant] == [p.mass for p in b.plant]
    assert not np.array_equal(a.states, c.states)
    assert all(0.8 * 0.8 <= p.mass <= 1.3 * 1.1 for p in a.plant)


def test_hover_holds_and_step_is_tracked() -> None:
    res = run(make_scenario(THREE, duration=8.0))
    final = res.positions[-1]
    goal = res.position_setpoints[-1]
    assert np.max(np.linalg.norm(final - goal, axis=1)) < 0.05
    assert np.all(res.status == FLYING)


def test_free_fall_hits_the_ground_at_the_closed_form_speed() -> None:
    # All engines stop at t = 0.1 s at 2 m: a straight drop, v = sqrt(2 g h), t = sqrt(2 h / g).
    falling = [drone("a", (0.0, 0.0, 2.0))]
    res = run(make_scenario(falling, duration=1.5, extra={"events": _all_rotors_fail("a", 0.1)}))
    assert res.status[0] == CRASHED
    assert res.touchdown_speed[0] == pytest.approx(math.sqrt(2 * G * 2.0), abs=G * 0.001)
    assert res.touchdown_time[0] == pytest.approx(0.1 + math.sqrt(2 * 2.0 / G), abs=0.0011)
    kinds = [e.kind for e in res.events]
    assert kinds.count("rotor_failure") == 4 and kinds[-1] == "crash"
    # A crashed drone stays where it hit.
    assert res.positions[-1, 0, 2] == 0.0


def test_wind_step_and_gust_push_a_falling_drone_by_the_closed_form() -> None:
    # No thrust from t = 0, level attitude: the wind force is the only horizontal force.
    winds = [
        {"type": "wind", "start": 0.0, "end": 10.0, "force": [0.4, 0.0, 0.0]},
        {"type": "wind", "start": 0.2, "end": 0.6, "shape": "gust", "force": [0.0, -0.8, 0.0]},
    ]
    extra = {"events": winds + _all_rotors_fail("a", 0.0)}
    res = run(make_scenario([drone("a", (0.0, 0.0, 50.0))], duration=1.0, extra=extra))
    m, t = 0.8, res.time
    x = res.positions[:, 0, 0]
    np.testing.assert_allclose(x, 0.5 * 0.4 / m * t**2, atol=1e-9)
    # After the gust the y velocity is its impulse over the mass: -0.8 * 0.4 / 2 / m.
    after = t > 0.6 + 1e-9
    vy_world = np.gradient(res.positions[:, 0, 1], t)
    assert vy_world[after][5] == pytest.approx(-0.8 * 0.4 / 2 / m, rel=1e-6)


def test_soft_descent_lands() -> None:
    descent = drone("a", (0.0, 0.0, 0.6), (0.5, (0.0, 0.0, 0.3)), (2.0, (0.0, 0.0, -0.05)))
    # Logged every control period, so the log holds every held thrust.
    res = run(make_scenario([descent], duration=6.0, extra={"simulation": {"dt_log": 0.005}}))
    assert res.status[0] == LANDED
    assert [e.kind for e in res.events] == ["touchdown"]
    # It goes straight down, level (no horizontal setpoint, no yaw), so eqs (1)
    # and (5) reduce to z'' = T / m - g, and the thrust is held over each 5 ms
    # control period: the sink rate at contact is the sum of (T_k / m - g) dt
    # over the periods before it plus the part of the last one.
    # (The attitude stays within 1e-12 rad of level: 1 - cos is then ~1e-24.)
    np.testing.assert_allclose(res.states[:, 0, L.ATTITUDE], 0.0, atol=1e-12)
    t_c = res.touchdown_time[0]
    dt = 0.005
    k = int(t_c // dt)  # the control period the contact falls in
    accel = res.inputs[: k + 1, 0, L.T] / 0.8 - G
    v_z = np.sum(accel[:k]) * dt + accel[k] * (t_c - k * dt)
    assert res.touchdown_speed[0] == pytest.approx(-v_z, abs=1e-9)
    assert res.touchdown_horizontal_speed is not None
    assert res.touchdown_horizontal_speed[0] == pytest.approx(0.0, abs=1e-9)
    # Under the default touchdown_speed_limit of 0.5 m/s: a landing.
    assert res.touchdown_speed[0] < 0.5


def test_a_drone_on_the_ground_rests_until_it_takes_off() -> None:
    drone = """
    [[drones.list]]
    id = "a"
    initial_position = [0.0, 0.0, 0.0]
    waypoints = [{ time = 1.0, position = [0.0, 0.0, 1.0] }]
    """
    res = run(make_scenario(drone, duration=6.0))
    before = res.time < 1.0
    np.testing.assert_allclose(res.positions[before, 0], 0.0, atol=1e-12)
    assert res.status[0] == FLYING
    assert res.positions[-1, 0, 2] == pytest.approx(1.0, abs=0.03)


def _rotor_failures(drone: str, time: float, rotors: tuple[int, ...]) -> list[Tables]:
    return [{"type": "rotor_failure", "time": time, "drone": drone, "rotor": r} for r in rotors]


def test_divergence_stops_or_crashes_as_the_scenario_says() -> None:
    # Two neighbouring engines of a plus quad stop: it flips over.
    hover = _drone("a", (0.0, 0.0, 5.0), (0.0, 0.0, 5.0))
    fail = {"events": _rotor_failures("a", 0.2, (1, 2))}
    with pytest.raises(DivergenceError, match=r"^flip.toml: drone a diverged at t = \d+\.\d{3} s"):
        run(make_scenario(hover, source="flip.toml", duration=3.0, extra=fail))
    res = run(make_scenario(hover, duration=3.0, on_divergence="crash", extra=fail))
    assert res.status[0] == CRASHED
    assert [e.kind for e in res.events] == ["rotor_failure", "rotor_failure", "motor_cut", "crash"]


def test_a_drone_whose_motors_are_cut_falls_ballistically_to_the_ground() -> None:
    # Two engines out: it flips, the failsafe cuts the motors, and from then on
    # it is a point mass under gravity. Fit the parabola to two logged samples
    # after the cut and predict the impact time and speed from it.
    hover = _drone("a", (0.0, 0.0, 5.0), (0.0, 0.0, 5.0))
    fail = {"events": _rotor_failures("a", 0.2, (1, 2))}
    res = run(make_scenario(hover, duration=3.0, on_divergence="crash", extra=fail))
    cut = next(e.time for e in res.events if e.kind == "motor_cut")
    after = np.flatnonzero(res.time > cut + 0.02)[:2]
    (t1, t2), (z1, z2) = res.time[after], res.positions[after, 0, 2]
    vz1 = (z2 - z1) / (t2 - t1) + 0.5 * G * (t2 - t1)  # world vertical speed at t1
    t_hit = t1 + (vz1 + math.sqrt(vz1**2 + 2 * G * z1)) / G
    assert res.touchdown_time[0] == pytest.approx(t_hit, abs=1.5e-3)  # one physics step
    assert res.touchdown_speed[0] == pytest.approx(math.sqrt(vz1**2 + 2 * G * z1), rel=2e-3)
    # x and y move at constant speed while it falls, and it lies still once down.
    falling = (res.time > cut) & (res.time < res.touchdown_time[0])
    xy = res.positions[falling, 0, :2]
    np.testing.assert_allclose(np.diff(xy, 2, axis=0), 0.0, atol=1e-9)
    assert np.all(res.positions[res.time > t_hit + 0.01, 0, 2] == 0.0)


def test_the_world_velocity_is_continuous_across_the_motor_cut() -> None:
    # The flip of the test above, logged at every 1 ms physics step. At the cut
    # the drone is far from level (pitch, roll and yaw all large), so the
    # velocity it falls with is the body velocity turned through all of eq. (5).
    hover = _drone("a", (0.0, 0.0, 5.0), (0.0, 0.0, 5.0))
    extra = {"simulation": FINE, "events": _rotor_failures("a", 0.2, (1, 2))}
    res = run(make_scenario(hover, duration=1.0, on_divergence="crash", extra=extra))
    assert [e.kind for e in res.events] == ["rotor_failure", "rotor_failure", "motor_cut"]
    rates = np.abs(res.states[:, 0, L.RATE_BODY]).sum(axis=1)
    j = int(np.flatnonzero(rates > 0.0)[-1])  # the last flying sample: the fall starts here
    h = res.time[1] - res.time[0]
    att = res.states[j, 0, L.ATTITUDE]
    assert np.all(np.abs(att) > 0.3)
    # Flying side: the cubic through the last four flying positions (error
    # ~ h^3 |p^(4)| / 4 ~ 1e-6 m/s at the ~10 rad/s of the flip; 1e-5 allowed).
    before = _velocity_by_extrapolation(
        res.time[j - 3 : j + 1], res.positions[j - 3 : j + 1, 0], res.time[j]
    )
    # Falling side: a point mass under gravity alone, p(t) = p_j + v (t - t_j)
    # - g (t - t_j)^2 / 2 e_z, exact to round-off; so v from the next sample.
    after = (res.positions[j + 1, 0] - res.positions[j, 0]) / h + [0.0, 0.0, 0.5 * G * h]
    np.testing.assert_allclose(after, before, atol=1e-5)
    assert np.linalg.norm(before) > 0.5  # a velocity worth turning
    # The fall is that parabola, and the logged body velocities of the falling
    # drone, turned to world by eq. (5) at the frozen attitude, are its slope.
    falling = np.arange(j + 1, len(res.time))
    dt = res.time[falling] - res.time[j]
    parabola = res.positions[j, 0] + np.outer(dt, after) - np.outer(0.5 * G * dt**2, [0, 0, 1])
    np.testing.assert_allclose(res.positions[falling, 0], parabola, atol=1e-9)
    slope = after - np.outer(G * dt, [0, 0, 1])
    np.testing.assert_allclose(_eq5_world_velocity(res.states[falling, 0]), slope, atol=1e-9)


def test_one_engine_out_spins_and_falls() -> None:
    # With one engine gone the yaw torque cannot be balanced: the drone spins up
    # and sinks until it hits the ground hard, tilted and yawed: the contact
    # speed goes through the whole of eq. (5). Logged at every 1 ms physics step.
    hover = _drone("a", (0.0, 0.0, 5.0), (0.0, 0.0, 5.0))
    extra = {"simulation": FINE, "events": _rotor_failures("a", 0.2, (1,))}
    res = run(make_scenario(hover, duration=4.0, extra=extra))
    assert res.status[0] == CRASHED
    assert [e.kind for e in res.events] == ["rotor_failure", "crash"]
    # The contact is the end of the step after the last logged flying sample.
    t_c = res.touchdown_time[0]
    last = np.flatnonzero(res.time < t_c - 1e-9)[-4:]
    th, ph = res.states[last[-1], 0, L.THETA], res.states[last[-1], 0, L.PHI]
    assert abs(th) > 0.1 and abs(ph) > 0.1
    # Its world velocity then, from the logged positions alone (the cubic
    # through the last four, extrapolated one step: error ~ h^3 |p^(4)| / 4,
    # with the thrust turning with the ~100 rad/s spin, |p^(4)| ~ 1e5 m/s^4,
    # so ~3e-5 m/s; 3e-4 allowed).
    v = _velocity_by_extrapolation(res.time[last], res.positions[last, 0], t_c)
    assert res.touchdown_speed[0] == pytest.approx(-v[2], abs=3e-4)
    assert res.touchdown_horizontal_speed is not None
    assert res.touchdown_horizontal_speed[0] == pytest.approx(math.hypot(v[0], v[1]), abs=3e-4)
    # It hit hard, yet slower than a free fall from 5 m (the thrust points up
    # while the tilt stays under 90 degrees): 0.5 m/s < v < sqrt(2 g 5).
    assert np.all(np.abs(res.states[:, 0, L.THETA : L.PSI]) < math.pi / 2)
    assert 0.5 < res.touchdown_speed[0] < math.sqrt(2 * G * 5.0)
    assert np.all(res.rotor_thrusts[res.time > 0.2, 0, 0] == 0.0)
    assert abs(res.states[-1, 0, L.PSI]) > 10.0


def test_mismatched_plant_is_held_by_integral_action() -> None:
    extra = {"mismatch": {"mass_scale": [1.5, 1.5], "inertia_scale": [0.7, 0.7]}}
    res = run(
        make_scenario(_drone("a", (0.0, 0.0, 5.0), (0.5, 0.0, 5.0)), duration=10.0, extra=extra)
    )
    assert res.plant[0].mass == pytest.approx(1.2)
    assert res.plant[0].jx == pytest.approx(0.7 * 1.8e-3)
    # Hover thrust of the heavier plant is found by the integrator.
    assert res.inputs[-1, 0, L.T] == pytest.approx(1.2 * G, rel=1e-3)
    assert np.linalg.norm(res.positions[-1, 0] - [0.5, 0.0, 5.0]) < 0.03


def test_linear_plant_runs_and_tracks() -> None:
    res = run(
        make_scenario(_drone("a", (0.0, 0.0, 5.0), (1.0, 0.0, 5.5)), duration=8.0, plant="linear")
    )
    assert np.linalg.norm(res.positions[-1, 0] - [1.0, 0.0, 5.5]) < 0.03


def test_sensor_noise_reaches_the_controller() -> None:
    extra = {"sensor_noise": {"position": 0.02}}
    quiet = run(make_scenario(_drone("a", (0.0, 0.0, 5.0), (0.0, 0.0, 5.0)), duration=1.0))
    noisy = run(
        make_scenario(_drone("a", (0.0, 0.0, 5.0), (0.0, 0.0, 5.0)), duration=1.0, extra=extra)
    )
    assert np.ptp(quiet.inputs[:, 0, L.T]) < 1e-9
    assert np.std(noisy.inputs[:, 0, L.T]) > 1e-3


def test_logs_have_the_documented_shapes() -> None:
    res = run(make_scenario(THREE, duration=1.0))
    assert res.time.shape == (101,)
    assert res.states.shape == (101, 3, 12)
    assert res.setpoints.shape == res.inputs.shape == res.rotor_thrusts.shape == (101, 3, 4)
    np.testing.assert_allclose(res.time[-1], 1.0)
    # Rotor thrusts stay within their limits and produce the logged wrench.
    assert res.rotor_thrusts.min() >= 0.0 and res.rotor_thrusts.max() <= 4.0
    np.testing.assert_allclose(res.inputs[..., L.T], res.rotor_thrusts.sum(axis=-1), atol=1e-12)


def test_touchdown_on_a_moving_deck_is_measured_against_it_and_the_drone_rides_it() -> None:
    # The drone sinks slowly in place; the deck slides under it and heaves. The
    # contact speed is relative to the deck, and once down the drone moves
    # exactly with the deck at the offset where it touched.
    deck = """
    [deck]
    position = [0.0, 0.0, 0.5]
    velocity = [0.2, 0.0]
    size = [6.0, 4.0]
    heave = { amplitude = 0.05, frequency = 0.5 }
    sway = { amplitude = 0.05, frequency = 0.5 }
    """
    drone = """
    [[drones.list]]
    id = "a"
    initial_position = [0.5, 0.3, 1.2]
    initial_yaw = 0.6
    waypoints = [{ time = 0.5, position = [0.5, 0.3, 0.2], yaw = 0.6 }]
    """
    sc = make_scenario(drone, duration=8.0, extra=deck)
    res = run(sc)
    assert sc.deck is not None
    assert res.status[0] == LANDED and bool(res.on_deck[0])
    t_c = res.touchdown_time[0]
    centre = sc.deck.state(t_c)
    assert res.touchdown_position is not None
    # It touched where it hovered, seen from the deck centre at that time.
    np.testing.assert_allclose(res.touchdown_position[0], [0.5, 0.3] - centre[:2], atol=0.02)
    later = res.time > t_c + 0.01
    carried = sc.deck.state(res.time[later])
    offset = res.touchdown_position[0]
    np.testing.assert_allclose(res.positions[later, 0, :2], carried[:, :2] + offset)
    np.testing.assert_allclose(res.positions[later, 0, 2], carried[:, 2])
    # Riding, level and yawed 0.6 rad, its body velocity turned to world by
    # eq. (5) is the deck's velocity (Deck.state's closed-form derivative),
    # which has all three parts (drive, sway, heave).
    np.testing.assert_allclose(res.states[later, 0, L.PSI], res.states[-1, 0, L.PSI])
    assert abs(res.states[-1, 0, L.PSI] - 0.6) < 0.05
    np.testing.assert_allclose(
        _eq5_world_velocity(res.states[later, 0]), carried[:, 3:], atol=1e-12
    )
    # The closing speed is the drone's sink rate plus the deck's rise rate at contact.
    before = np.flatnonzero(res.time < t_c)[-2:]
    sink = -np.diff(res.positions[before, 0, 2])[0] / np.diff(res.time[before])[0]
    assert res.touchdown_speed[0] == pytest.approx(sink + centre[5], abs=0.03)
    assert res.touchdown_horizontal_speed is not None
    # Hovering in place, its speed relative to the deck is the deck's: 0.2 m/s
    # along x and the sway's rate along y.
    assert res.touchdown_horizontal_speed[0] == pytest.approx(math.hypot(0.2, centre[4]), abs=0.03)


def test_flying_into_the_decks_side_is_a_crash() -> None:
    deck = """
    [deck]
    position = [3.0, 0.0, 0.5]
    velocity = [0.0, 0.0]
    heave = { amplitude = 0.0 }
    """
    drone = """
    [[drones.list]]
    id = "a"
    initial_position = [-0.5, 0.0, 0.3]
    waypoints = [{ time = 0.2, position = [1.0, 0.0, 0.3] }]
    """
    res = run(make_scenario(drone, duration=4.0, extra=deck))
    assert res.status[0] == CRASHED
    (crash,) = [e for e in res.events if e.kind == "crash"]
    assert "side" in crash.detail
    # It hit the deck's edge, at x = 0 (the footprint is 6 m long around x = 3).
    assert res.touchdown_position[0][0] == pytest.approx(-3.0, abs=0.02)
