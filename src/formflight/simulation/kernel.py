"""The compiled hot loop: controller, mixer and RK4 plant for every drone.

Drones do not interact between planner ticks, so ``advance`` runs each drone's
whole chunk of steps in one thread (``prange`` over drones, steps inside),
which keeps a drone's state in cache and returns to Python once per planner
period. One implementation serves 1 drone and 10,000.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from formflight._jit import FASTMATH
from formflight.control.laws import control_row
from formflight.dynamics import layout as L
from formflight.dynamics.mixer import allocate_row, apply_mixer_row, fill_mixer
from formflight.dynamics.model import LINEAR, linear_row, nonlinear_row, world_vertical_speed
from formflight.simulation.noise import normal

FLYING, LANDED, CRASHED, DIVERGED = 0, 1, 2, 3
STATUS_NAMES = ("flying", "landed", "crashed", "diverged")
REASON_NONE, REASON_NONFINITE, REASON_ATTITUDE, REASON_IMPACT = 0, 1, 2, 3
REASON_NAMES = ("", "non-finite state", "runaway attitude", "hard touchdown")

# Wind table columns: start [s], end [s], shape, force x, y, z [N; world].
W_T0, W_T1, W_SHAPE, W_FX = 0, 1, 2, 3
N_WIND_COLS = 6
WIND_STEP, WIND_GUST = 0, 1
# Contact record columns: time [s], speed [m/s], tilt [rad], reason code.
C_TIME, C_SPEED, C_TILT, C_REASON = 0, 1, 2, 3
N_CONTACT_COLS = 4
# Height above the ground a drone must reach before a contact counts as a touchdown [m].
AIRBORNE_HEIGHT = 0.05


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def wind_force(wind, mask, i, t, out):
    """World force on drone i at time t from the wind table [N]: steps and 1-cos gusts."""
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    for e in range(wind.shape[0]):
        t0 = wind[e, W_T0]
        t1 = wind[e, W_T1]
        if not mask[e, i] or t < t0 or t >= t1:
            continue
        scale = 1.0
        if wind[e, W_SHAPE] == WIND_GUST:
            scale = 0.5 * (1.0 - math.cos(2.0 * math.pi * (t - t0) / (t1 - t0)))
        for c in range(3):
            out[c] += scale * wind[e, W_FX + c]


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def _rk4(rhs, p, x, u, wind, mask, i, t, h, k1, k2, k3, k4, tmp, force, out):
    """One classical RK4 step of the plant ``rhs`` from x at time t to out at t + h."""
    n = x.shape[0]
    wind_force(wind, mask, i, t, force)
    rhs(p, x, u, force, k1)
    for s in range(n):
        tmp[s] = x[s] + 0.5 * h * k1[s]
    wind_force(wind, mask, i, t + 0.5 * h, force)
    rhs(p, tmp, u, force, k2)
    for s in range(n):
        tmp[s] = x[s] + 0.5 * h * k2[s]
    rhs(p, tmp, u, force, k3)
    for s in range(n):
        tmp[s] = x[s] + h * k3[s]
    wind_force(wind, mask, i, t + h, force)
    rhs(p, tmp, u, force, k4)
    for s in range(n):
        out[s] = x[s] + h / 6.0 * (k1[s] + 2.0 * k2[s] + 2.0 * k3[s] + k4[s])


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def _tilt(x):
    """Angle between body z and the vertical [rad]."""
    c = math.cos(x[L.THETA]) * math.cos(x[L.PHI])
    return math.acos(min(max(c, -1.0), 1.0))


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def _stop_motion(x):
    """Zero the body velocities and rates: the ground holds the drone."""
    for s in range(L.THETA):
        x[s] = 0.0


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def _fly_drone(rhs, i, a, c):
    """Advance drone i through one chunk; ``a`` is the tuple of ``advance``'s arguments."""
    (state, memory, saturated, status, airborne, contact, k0, n_steps, log_final, substeps,
     dt_physics, plant_params, mixer_kind, alloc, ctrl_kind, gains, dt_control, setpoint,
     fail_time, wind, wind_mask, noise_std, noise_key, ground_z, touchdown_limit,
     max_landing_tilt, max_tilt, crash_on_divergence, log_every, log_state, log_setpoint,
     log_input, log_rotor) = a  # fmt: skip
    use_noise = c
    x = state[i].copy()
    xn = np.empty(L.N_STATE)
    meas = np.empty(L.N_STATE)
    k1 = np.empty(L.N_STATE)
    k2 = np.empty(L.N_STATE)
    k3 = np.empty(L.N_STATE)
    k4 = np.empty(L.N_STATE)
    tmp = np.empty(L.N_STATE)
    force = np.empty(3)
    cmd = np.empty(L.N_INPUT)
    wrench = np.zeros(L.N_INPUT)
    rotors = np.zeros(L.N_ROTOR)
    health = np.ones(L.N_ROTOR)
    mixer = np.empty((L.N_ROTOR, L.N_ROTOR))
    p = plant_params[i]
    fill_mixer(p[L.P_ARM], p[L.P_KMT], mixer_kind, mixer)
    mem = memory[i]
    sat = saturated[i]
    st = status[i]
    up = airborne[i]
    total = n_steps + 1 if log_final else n_steps
    for j in range(total):
        k = k0 + j
        t = k * dt_control
        if st == FLYING:
            for s in range(L.N_STATE):
                meas[s] = x[s]
                if use_noise:
                    meas[s] += noise_std[s] * normal(noise_key, i, k, s)
            control_row(ctrl_kind, gains, meas, setpoint[i], mem, sat, dt_control, cmd)
            for r in range(L.N_ROTOR):
                health[r] = 0.0 if t >= fail_time[i, r] else 1.0
            sat = allocate_row(alloc, cmd, p[L.P_TMAX], health, rotors)
            apply_mixer_row(mixer, rotors, wrench)
        else:
            wrench[:] = 0.0
            rotors[:] = 0.0
        if k % log_every == 0:
            slot = k // log_every
            log_state[slot, i, :] = x
            log_setpoint[slot, i, :] = setpoint[i]
            log_input[slot, i, :] = wrench
            log_rotor[slot, i, :] = rotors
        if j == n_steps or st != FLYING:
            continue
        for sub in range(substeps):
            ts = t + sub * dt_physics
            changed = False
            for r in range(L.N_ROTOR):
                if health[r] == 1.0 and ts >= fail_time[i, r]:
                    health[r] = 0.0
                    rotors[r] = 0.0
                    changed = True
            if changed:
                apply_mixer_row(mixer, rotors, wrench)
            _rk4(rhs, p, x, wrench, wind, wind_mask, i, ts, dt_physics,
                 k1, k2, k3, k4, tmp, force, xn)  # fmt: skip
            finite = True
            for s in range(L.N_STATE):
                if not math.isfinite(xn[s]):
                    finite = False
            if not finite or abs(xn[L.THETA]) > max_tilt or abs(xn[L.PHI]) > max_tilt:
                st = CRASHED if crash_on_divergence else DIVERGED
                contact[i, C_TIME] = ts + dt_physics
                contact[i, C_SPEED] = math.nan
                contact[i, C_TILT] = _tilt(x)
                contact[i, C_REASON] = REASON_NONFINITE if not finite else REASON_ATTITUDE
                break
            x[:] = xn
            if x[L.Z] < ground_z:
                if up:
                    speed = -world_vertical_speed(x)
                    tilt = _tilt(x)
                    ok = speed <= touchdown_limit and tilt <= max_landing_tilt
                    st = LANDED if ok else CRASHED
                    contact[i, C_TIME] = ts + dt_physics
                    contact[i, C_SPEED] = speed
                    contact[i, C_TILT] = tilt
                    contact[i, C_REASON] = REASON_NONE if ok else REASON_IMPACT
                x[L.Z] = ground_z
                _stop_motion(x)
                if st != FLYING:
                    break
            elif not up and x[L.Z] > ground_z + AIRBORNE_HEIGHT:
                up = True
    state[i, :] = x
    saturated[i] = sat
    status[i] = st
    airborne[i] = up


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def _any_noise(noise_std):
    for s in range(noise_std.shape[0]):
        if noise_std[s] > 0.0:
            return True
    return False


@nb.njit(parallel=True, cache=True, fastmath=FASTMATH)
def _advance_parallel(plant_kind, a):
    use_noise = _any_noise(a[21])
    for i in nb.prange(a[0].shape[0]):
        if plant_kind == LINEAR:
            _fly_drone(linear_row, i, a, use_noise)
        else:
            _fly_drone(nonlinear_row, i, a, use_noise)


@nb.njit(cache=True, fastmath=FASTMATH)
def _advance_serial(plant_kind, a):
    use_noise = _any_noise(a[21])
    for i in range(a[0].shape[0]):
        if plant_kind == LINEAR:
            _fly_drone(linear_row, i, a, use_noise)
        else:
            _fly_drone(nonlinear_row, i, a, use_noise)


# Below this many drone-steps per call, waking the thread pool costs more than it saves.
PARALLEL_MIN_WORK = 20_000


def advance(plant_kind: int, args: tuple) -> None:
    """Advance every drone by ``n_steps`` control periods from global control step ``k0``.

    ``args`` is the tuple ``(state, memory, saturated, status, airborne,
    contact, k0, n_steps, log_final, substeps, dt_physics, plant_params,
    mixer_kind, alloc, ctrl_kind, gains, dt_control, setpoint, fail_time, wind,
    wind_mask, noise_std, noise_key, ground_z, touchdown_limit,
    max_landing_tilt, max_tilt, crash_on_divergence, log_every, log_state,
    log_setpoint, log_input, log_rotor)``.

    Per control step: measure (state plus seeded noise), apply the law, allocate
    to rotors through the controller model's inverse mixer (clip, health), form
    the wrench with the plant's own mixer, then ``substeps`` RK4 steps of
    ``dt_physics`` with that wrench held (zero-order hold). Rotor failures take
    effect at the first physics step at or after their time. Drones that are
    not flying are frozen. Every ``log_every`` control steps the state before
    the step, the setpoint, the applied wrench and the rotor thrusts go to the
    log at slot ``k // log_every``; with ``log_final`` one more slot is logged
    after the last step. All arrays but the log are updated in place. The
    plant is chosen here, outside the loops, so each loop is compiled for one
    plant.
    """
    work = args[0].shape[0] * args[7] * args[9]
    if work >= PARALLEL_MIN_WORK:
        _advance_parallel(plant_kind, args)
    else:
        _advance_serial(plant_kind, args)
