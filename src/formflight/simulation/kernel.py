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
from formflight.dynamics.deck import DS_VX, DS_VZ, DS_X, DS_Y, DS_Z, deck_state, surface_height
from formflight.dynamics.mixer import allocate_row, apply_mixer_row, fill_mixer
from formflight.dynamics.model import (
    LINEAR,
    N_TRIG,
    NONLINEAR,
    fill_trig,
    linear_trig_row,
    nonlinear_trig_row,
    set_world_velocity,
    world_velocity,
)
from formflight.result import CRASHED, DIVERGED, FALLING, FLYING, LANDED
from formflight.simulation.noise import normal

# Why a contact ended a flight (the contact record's C_REASON column).
REASON_NONE, REASON_NONFINITE, REASON_ATTITUDE, REASON_IMPACT, REASON_SIDE = 0, 1, 2, 3, 4
REASON_NAMES = ("", "non-finite state", "runaway attitude", "hard touchdown", "hit the deck's side")

# Wind table columns: start [s], end [s], shape, force x, y, z [N; world].
W_T0, W_T1, W_SHAPE, W_FX = 0, 1, 2, 3
N_WIND_COLS = 6
WIND_STEP, WIND_GUST = 0, 1
# Contact record columns: time [s]; closing speed normal to the surface and
# horizontal speed, both relative to it [m/s]; tilt [rad]; reason code; where
# it touched (relative to the deck centre on the deck, else world x, y) [m];
# 1 if on the deck; a falling drone's world velocity [m/s]; when the failsafe
# cut the motors [s].
(C_TIME, C_SPEED, C_HSPEED, C_TILT, C_REASON, C_DX, C_DY, C_ON_DECK, C_VX, C_VY, C_VZ,
 C_CUT_TIME) = range(12)  # fmt: skip
N_CONTACT_COLS = 12
# Positions in the argument tuple of ``advance`` that the dispatch (and the bench) reads;
# the log offset follows log_every, then the four logs.
A_STATE, A_N_STEPS, A_SUBSTEPS, A_SETPOINT, A_NOISE_STD, A_LOG_EVERY = 0, 7, 9, 17, 21, 29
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


# Below this angle step [rad] the series of _rotate are exact to double precision
# (the first omitted term, d^9/9!, is under 1e-17).
_SERIES_MAX = 0.05
_I6, _I12, _I20, _I30, _I42, _I56 = 1 / 6, 1 / 12, 1 / 20, 1 / 30, 1 / 42, 1 / 56


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def _rotate(s0, c0, d):
    """sin and cos of (a + d) from those of a, by the angle-addition formulas."""
    if abs(d) < _SERIES_MAX:
        d2 = d * d
        sd = d * (1.0 - d2 * _I6 * (1.0 - d2 * _I20 * (1.0 - d2 * _I42)))
        cd = 1.0 - d2 * 0.5 * (1.0 - d2 * _I12 * (1.0 - d2 * _I30 * (1.0 - d2 * _I56)))
    else:
        sd = math.sin(d)
        cd = math.cos(d)
    return s0 * cd + c0 * sd, c0 * cd - s0 * sd


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def _shifted_trig(trig0, x0, x, trig):
    """Attitude sines and cosines of an RK4 stage state x from those of the step's start x0.

    Within one physics step the angles move by a few milliradians, so a short
    series replaces the 6 library calls of every stage but the first.
    """
    for ang in range(3):
        sn, cs = _rotate(trig0[2 * ang], trig0[2 * ang + 1], x[L.THETA + ang] - x0[L.THETA + ang])
        trig[2 * ang] = sn
        trig[2 * ang + 1] = cs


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
def _touch(x, i, contact, t, v, over, centre):
    """Record drone i's contact with the surface at time t, at world velocity ``v`` (3,).

    Speeds are relative to the surface: the deck's (its state in ``centre``)
    where ``over`` it, else the still ground. Returns the closing speed.
    """
    dvx = centre[DS_VX] if over else 0.0
    dvy = centre[DS_VX + 1] if over else 0.0
    dvz = centre[DS_VZ] if over else 0.0
    speed = dvz - v[2]
    contact[i, C_TIME] = t
    contact[i, C_SPEED] = speed
    contact[i, C_HSPEED] = math.hypot(v[0] - dvx, v[1] - dvy)
    contact[i, C_TILT] = _tilt(x)
    contact[i, C_ON_DECK] = 1.0 if over else 0.0
    contact[i, C_DX] = x[L.X] - centre[DS_X] if over else x[L.X]
    contact[i, C_DY] = x[L.Y] - centre[DS_Y] if over else x[L.Y]
    return speed


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def _ride(x, i, contact, deck, t, centre, rot):
    """Put drone i, down on the deck, where the deck carries it at time t: level, at rest on it."""
    deck_state(deck, t, centre)
    x[L.X] = centre[DS_X] + contact[i, C_DX]
    x[L.Y] = centre[DS_Y] + contact[i, C_DY]
    x[L.Z] = centre[DS_Z]
    x[L.THETA] = 0.0
    x[L.PHI] = 0.0
    for s in range(L.WX, L.WZ + 1):
        x[s] = 0.0
    set_world_velocity(x, centre[DS_VX : DS_VZ + 1], rot)


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def _fall(x, i, contact, p, deck, ground_z, t, n_sub, h, wind, wind_mask, force, centre, rot):
    """Drone i falls with its motors cut for ``n_sub`` steps of h from time t.

    A point mass under gravity and the wind force, integrated exactly for a
    force held over each step; the attitude stays as it was when the motors
    were cut (eq. 6 cannot follow a tumble). Returns the new status.
    """
    v = contact[i, C_VX : C_VZ + 1]
    for sub in range(n_sub):
        ts = t + sub * h
        wind_force(wind, wind_mask, i, ts, force)
        for c in range(3):
            acc = force[c] * p[L.P_INV_MASS] - (p[L.P_G] if c == 2 else 0.0)
            x[L.X + c] += h * v[c] + 0.5 * h * h * acc
            v[c] += h * acc
        surf, over = surface_height(deck, ground_z, ts + h, x[L.X], x[L.Y], centre)
        if x[L.Z] <= surf:
            x[L.Z] = surf
            _touch(x, i, contact, ts + h, v, over, centre)
            contact[i, C_REASON] = REASON_IMPACT
            _stop_motion(x)
            return CRASHED
    for s in range(L.WX, L.WZ + 1):
        x[s] = 0.0
    set_world_velocity(x, v, rot)
    return FALLING


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def _fly_drones(rhs, lo, hi, a, use_noise):
    """Advance drones ``lo`` to ``hi - 1`` of plant ``rhs`` through one chunk.

    ``a`` is ``advance``'s ``args``. The work arrays are allocated here once
    for the block, not once per drone. The serial loop and each iteration of
    the parallel one run this same compiled code, so a drone flies the same
    bits alone or in a swarm, in the serial loop or the parallel one
    (tests/simulation/test_kernel_drones.py). With one call per drone from
    each loop, the serial and the parallel loop differed in the last bits.
    """
    # Separate small arrays, not views of one buffer: the compiler then knows
    # they do not alias and keeps the RK4 stages in registers.
    x = np.empty(L.N_STATE)
    xn = np.empty(L.N_STATE)
    meas = np.empty(L.N_STATE)
    k1 = np.empty(L.N_STATE)
    k2 = np.empty(L.N_STATE)
    k3 = np.empty(L.N_STATE)
    k4 = np.empty(L.N_STATE)
    tmp = np.empty(L.N_STATE)
    force = np.empty(3)
    cmd = np.empty(L.N_INPUT)
    wrench = np.empty(L.N_INPUT)
    rotors = np.empty(L.N_ROTOR)
    health = np.empty(L.N_ROTOR)
    mixer = np.empty((L.N_ROTOR, L.N_ROTOR))
    trig0 = np.empty(N_TRIG)
    trig = np.empty(N_TRIG)
    centre = np.empty(6)
    rot = np.empty((3, 3))
    vw = np.empty(3)
    for i in range(lo, hi):
        _fly_drone(rhs, i, a, use_noise, x, xn, meas, k1, k2, k3, k4, tmp, force, cmd, wrench,
                   rotors, health, mixer, trig0, trig, centre, rot, vw)  # fmt: skip


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def _fly_drone(rhs, i, a, use_noise, x, xn, meas, k1, k2, k3, k4, tmp, force, cmd, wrench,
               rotors, health, mixer, trig0, trig, centre, rot, vw):  # fmt: skip
    """Advance drone i through one chunk in the block's work arrays (``_fly_drones``)."""
    (state, memory, saturated, status, airborne, contact, k0, n_steps, log_final, substeps,
     dt_physics, plant_params, mixer_kind, alloc, ctrl_kind, gains, dt_control, setpoint,
     fail_time, wind, wind_mask, noise_std, noise_key, ground_z, deck, touchdown_limit,
     max_landing_tilt, max_tilt, crash_on_divergence, log_every, log_offset, log_state,
     log_setpoint, log_input, log_rotor) = a  # fmt: skip
    # Each drone starts as it would in arrays of its own: only the state is carried.
    x[:] = state[i]
    wrench[:] = 0.0
    rotors[:] = 0.0
    health[:] = 1.0
    centre[:] = 0.0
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
        slot = k // log_every - log_offset
        if k % log_every == 0 and 0 <= slot < log_state.shape[0]:
            log_state[slot, i, :] = x
            log_setpoint[slot, i, :] = setpoint[i]
            log_input[slot, i, :] = wrench
            log_rotor[slot, i, :] = rotors
        if j == n_steps:
            continue
        if st == FALLING:
            st = _fall(x, i, contact, p, deck, ground_z, t, substeps, dt_physics, wind,
                       wind_mask, force, centre, rot)  # fmt: skip
            continue
        if st != FLYING:
            if contact[i, C_ON_DECK] == 1.0:
                _ride(x, i, contact, deck, t + dt_control, centre, rot)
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
            # Classical RK4 with the wrench held. The stages are written out
            # here: as a function of their own they measured about 3x slower.
            h = dt_physics
            h6 = h / 6.0
            if sub == 0:  # exact once a control period, carried by the series between
                fill_trig(x, trig0)
            wind_force(wind, wind_mask, i, ts, force)
            rhs(p, x, trig0, wrench, force, k1)
            for s in range(L.N_STATE):
                tmp[s] = x[s] + 0.5 * h * k1[s]
            _shifted_trig(trig0, x, tmp, trig)
            wind_force(wind, wind_mask, i, ts + 0.5 * h, force)
            rhs(p, tmp, trig, wrench, force, k2)
            for s in range(L.N_STATE):
                tmp[s] = x[s] + 0.5 * h * k2[s]
            _shifted_trig(trig0, x, tmp, trig)
            rhs(p, tmp, trig, wrench, force, k3)
            for s in range(L.N_STATE):
                tmp[s] = x[s] + h * k3[s]
            _shifted_trig(trig0, x, tmp, trig)
            wind_force(wind, wind_mask, i, ts + h, force)
            rhs(p, tmp, trig, wrench, force, k4)
            for s in range(L.N_STATE):
                xn[s] = x[s] + h6 * (k1[s] + 2.0 * k2[s] + 2.0 * k3[s] + k4[s])
            finite = True
            for s in range(L.N_STATE):
                if not math.isfinite(xn[s]):
                    finite = False
            if not finite or abs(xn[L.THETA]) > max_tilt or abs(xn[L.PHI]) > max_tilt:
                if finite and crash_on_divergence:
                    # The failsafe cuts the motors; from the last good state it falls.
                    st = FALLING
                    contact[i, C_CUT_TIME] = ts + dt_physics
                    world_velocity(x, rot, vw)
                    contact[i, C_VX : C_VZ + 1] = vw
                    st = _fall(x, i, contact, p, deck, ground_z, ts, substeps - sub, dt_physics,
                               wind, wind_mask, force, centre, rot)  # fmt: skip
                    break
                st = CRASHED if crash_on_divergence else DIVERGED
                contact[i, C_TIME] = ts + dt_physics
                contact[i, C_SPEED] = math.nan
                contact[i, C_TILT] = _tilt(x)
                contact[i, C_REASON] = REASON_NONFINITE if not finite else REASON_ATTITUDE
                break
            surf, over = surface_height(deck, ground_z, ts + h, xn[L.X], xn[L.Y], centre)
            if xn[L.Z] >= surf:
                _shifted_trig(trig0, x, xn, trig)
                trig0[:] = trig
                x[:] = xn
                if not up and x[L.Z] > surf + AIRBORNE_HEIGHT:
                    up = True
            elif not up:
                _stop_motion(x)  # resting on the ground: it holds the drone where it is
            else:
                # Over the deck now but not a step ago: it flew into the deck's side.
                side = over and not surface_height(deck, ground_z, ts, x[L.X], x[L.Y], centre)[1]
                surface_height(deck, ground_z, ts + h, xn[L.X], xn[L.Y], centre)
                x[:] = xn
                x[L.Z] = surf
                world_velocity(x, rot, vw)
                speed = _touch(x, i, contact, ts + h, vw, over, centre)
                ok = not side and speed <= touchdown_limit and _tilt(x) <= max_landing_tilt
                st = LANDED if ok else CRASHED
                contact[i, C_REASON] = (
                    REASON_NONE if ok else (REASON_SIDE if side else REASON_IMPACT)
                )
                if over:
                    _ride(x, i, contact, deck, ts + h, centre, rot)
                else:
                    _stop_motion(x)
                break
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


# The plant is fixed at compile time: ``_fly_drones`` is inlined into one
# wrapper per plant (a run-time plant switch inside the RK4 stages costs about
# 3x), and the wrappers are ordinary calls from the loops, once per block of
# drones and chunk.
@nb.njit(cache=True, fastmath=FASTMATH)
def _fly_nonlinear(lo, hi, a, use_noise):
    _fly_drones(nonlinear_trig_row, lo, hi, a, use_noise)


@nb.njit(cache=True, fastmath=FASTMATH)
def _fly_linear(lo, hi, a, use_noise):
    _fly_drones(linear_trig_row, lo, hi, a, use_noise)


# Drones per block, one iteration of the parallel loop: small next to the
# drones per thread (10,000 drones on 2 threads are 157 blocks each), large
# enough that the block's allocations cost nothing.
BLOCK = 32


@nb.njit(parallel=True, cache=True, fastmath=FASTMATH)
def _parallel_nonlinear(a):
    use_noise = _any_noise(a[A_NOISE_STD])
    n = a[A_STATE].shape[0]
    for b in nb.prange((n + BLOCK - 1) // BLOCK):
        _fly_nonlinear(b * BLOCK, min(n, (b + 1) * BLOCK), a, use_noise)


@nb.njit(parallel=True, cache=True, fastmath=FASTMATH)
def _parallel_linear(a):
    use_noise = _any_noise(a[A_NOISE_STD])
    n = a[A_STATE].shape[0]
    for b in nb.prange((n + BLOCK - 1) // BLOCK):
        _fly_linear(b * BLOCK, min(n, (b + 1) * BLOCK), a, use_noise)


@nb.njit(cache=True, fastmath=FASTMATH)
def _serial_nonlinear(a):
    _fly_nonlinear(0, a[A_STATE].shape[0], a, _any_noise(a[A_NOISE_STD]))


@nb.njit(cache=True, fastmath=FASTMATH)
def _serial_linear(a):
    _fly_linear(0, a[A_STATE].shape[0], a, _any_noise(a[A_NOISE_STD]))


# The loops by (plant, parallel); ``law_kernel`` compiles copies of them for a registered law.
LOOPS = {
    (NONLINEAR, True): _parallel_nonlinear,
    (LINEAR, True): _parallel_linear,
    (NONLINEAR, False): _serial_nonlinear,
    (LINEAR, False): _serial_linear,
}
# Below this many drone-steps a call, waking the worker threads costs more
# than they save (their wake-up latency on a busy machine is 0.1-1 ms).
PARALLEL_MIN_WORK = 10_000


def advance(plant_kind: int, args: tuple, loops: dict | None = None) -> None:
    """Advance every drone by ``n_steps`` control periods from global control step ``k0``.

    ``args`` is the tuple ``(state, memory, saturated, status, airborne,
    contact, k0, n_steps, log_final, substeps, dt_physics, plant_params,
    mixer_kind, alloc, ctrl_kind, gains, dt_control, setpoint, fail_time, wind,
    wind_mask, noise_std, noise_key, ground_z, deck, touchdown_limit,
    max_landing_tilt, max_tilt, crash_on_divergence, log_every, log_offset,
    log_state, log_setpoint, log_input, log_rotor)``.

    Per control step: measure (state plus seeded noise), apply the law, allocate
    to rotors through the controller model's inverse mixer (clip, health), form
    the wrench with the plant's own mixer, then ``substeps`` RK4 steps of
    ``dt_physics`` with that wrench held (zero-order hold). Rotor failures take
    effect at the first physics step at or after their time. A drone whose
    attitude runs past ``max_tilt`` diverges, or, with
    ``crash_on_divergence``, has its motors cut and falls (``FALLING``) until
    it hits the surface. The surface is the deck (``dynamics.deck``) where
    a drone is over it, else the ground at ``ground_z``; contact speeds are
    relative to it. A drone down on the deck rides it; other drones that are
    not flying are frozen. Every ``log_every`` control steps the state before
    the step, the setpoint, the applied wrench and the rotor thrusts go to the
    log at row ``k // log_every - log_offset`` (the log arrays may be a buffer
    that holds only some samples; rows outside it are not written); with
    ``log_final`` one more slot is logged after the last step. All arrays but
    the log are updated in place. The plant is chosen here, outside the loops,
    so each loop is compiled for one plant. ``loops`` replaces ``LOOPS``
    (``law_kernel.loops_for``, for a registered law).
    """
    work = args[A_STATE].shape[0] * args[A_N_STEPS] * args[A_SUBSTEPS]
    (LOOPS if loops is None else loops)[plant_kind, work >= PARALLEL_MIN_WORK](args)
