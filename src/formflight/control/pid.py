"""A cascaded PID, registered as ``"pid"``: the example of a law added from outside.

The structure is the multicopter cascade of PX4 ("Controller Diagrams",
docs.px4.io/main/en/flight_stack/controller_diagrams: position P, velocity
PID, acceleration to thrust and attitude, attitude P, rate PID), the one that
gym-pybullet-drones' ``DSLPIDControl`` (position PID to a thrust vector and
attitude, attitude PID to torques) and RotorPy's ``SE3Control`` (position PD,
attitude PD) fold into two loops. Nothing of it is from the thesis; the
gains are ours. Per drone, every control period, on the measured state:

1. **Position, P (PI with ``ki_pos``)**, world frame:
   ``v_r = K_p (p_r - p) + K_ip int (p_r - p)``, its horizontal magnitude
   limited to ``max_speed`` and its vertical part to ``max_climb``.
2. **Velocity, PI**: ``a_r = K_v (v_r - v) + K_iv int (v_r - v)`` with ``v``
   the world velocity of eq. (5).
3. **Acceleration to thrust and attitude** (as ``control.smc`` does): the
   horizontal part, turned into the heading frame by the measured yaw and
   limited to ``g tan(max_tilt)``, gives ``theta_r = atan(-a_hx / g)``,
   ``phi_r = atan(a_hy cos(theta_r) / g)``; the vertical part the thrust
   ``T = m (g + a_rz) / (cos(theta) cos(phi))``.
4. **Attitude, P, to rates**: Euler-rate references
   ``k_att (phi_r - phi)``, ``k_att (theta_r - theta)``,
   ``k_yaw wrap(psi_r - psi)``, turned into body-rate references by the
   inverse of eq. (6).
5. **Rates, P, to moments**: ``M = J k_rate (w_r - w)`` (``k_rate_yaw`` for
   z), J from the controller's model. Steps 4 and 5 together are a PD on the
   attitude with the derivative taken from the measured rates.

The integrators (forward Euler, as LQR-I: the input of step k uses the sums
before step k's error is added) are the memory, ``(N, 6)``: position then
velocity error, world frame [m s, m]. Anti-windup as LQR-I: while the
previous allocation saturated a rotor (and, for the horizontal ones, while
the tilt limit cuts the acceleration) an integrator does not grow further in
the direction it points, and each is clamped to its limit.

At hover the law is linear to first order, which ``tests/control/test_pid``
checks against python-control's simulation of the same cascade on the linear
model of eqs (30), (35) and (37).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from formflight._jit import FASTMATH
from formflight.control.lqr import wrap_angle
from formflight.control.registry import kind_of, register_controller
from formflight.dynamics import layout as L
from formflight.dynamics.params import QuadParams
from formflight.errors import ControllerDesignError

NAME = "pid"
# Packed gain vector: the controller's model, then per loop its horizontal and
# vertical gains, then the limits.
_MASS, _G, _JX, _JY, _JZ = range(5)
_KP_XY, _KP_Z, _KIP_XY, _KIP_Z = range(5, 9)
_KV_XY, _KV_Z, _KIV_XY, _KIV_Z = range(9, 13)
_K_ATT, _K_YAW, _K_RATE, _K_RATE_YAW = range(13, 17)
_MAX_SPEED, _MAX_CLIMB, _TAN_TILT, _POS_LIMIT, _VEL_LIMIT = range(17, 22)
N_PACKED = 22
# Memory: integrals of the position error (3) and of the velocity error (3), world frame.
_M_POS, _M_VEL = 0, 3
MEMORY_SIZE = 6


@dataclass(frozen=True)
class PIDGains:
    """Gains of the cascaded PID (see the module docstring), designed for one model.

    Attributes
    ----------
    params : QuadParams
        The controller's model (m, g, Jx, Jy, Jz).
    kp_pos, ki_pos, kv, ki_vel : tuple of 2 float
        Position P [1/s] and I [1/s^2], velocity P [1/s] and I [1/s^2] gains,
        ``(horizontal, vertical)``.
    k_att, k_yaw : float
        Attitude P gains, roll and pitch, and yaw [1/s].
    k_rate, k_rate_yaw : float
        Rate P gains, roll and pitch, and yaw [1/s].
    max_speed, max_climb : float
        Limits on the horizontal and vertical velocity reference [m/s].
    max_tilt : float
        Limit on the tilt of the attitude reference [rad].
    pos_limit, vel_limit : float
        Clamps on the position [m s] and velocity [m] integrators.
    """

    params: QuadParams
    kp_pos: tuple[float, float]
    ki_pos: tuple[float, float]
    kv: tuple[float, float]
    ki_vel: tuple[float, float]
    k_att: float
    k_yaw: float
    k_rate: float
    k_rate_yaw: float
    max_speed: float
    max_climb: float
    max_tilt: float
    pos_limit: float
    vel_limit: float
    name: str = field(default=NAME, init=False)
    memory_size: int = field(default=MEMORY_SIZE, init=False)

    @property
    def kind(self) -> int:
        """The kind code ``register_controller`` gave ``"pid"``."""
        return kind_of(NAME)

    def packed(self) -> np.ndarray:
        """The flat gain vector the compiled law reads."""
        m = self.params
        g = np.empty(N_PACKED)
        g[_MASS], g[_G], g[_JX], g[_JY], g[_JZ] = m.mass, m.g, m.jx, m.jy, m.jz
        g[_KP_XY], g[_KP_Z] = self.kp_pos
        g[_KIP_XY], g[_KIP_Z] = self.ki_pos
        g[_KV_XY], g[_KV_Z] = self.kv
        g[_KIV_XY], g[_KIV_Z] = self.ki_vel
        g[_K_ATT], g[_K_YAW], g[_K_RATE], g[_K_RATE_YAW] = (
            self.k_att, self.k_yaw, self.k_rate, self.k_rate_yaw,
        )  # fmt: skip
        g[_MAX_SPEED], g[_MAX_CLIMB] = self.max_speed, self.max_climb
        g[_TAN_TILT] = math.tan(self.max_tilt)
        g[_POS_LIMIT], g[_VEL_LIMIT] = self.pos_limit, self.vel_limit
        return g

    def initial_memory(self, state: np.ndarray) -> np.ndarray:
        """Memory ``(N, 6)`` for drones starting at ``state`` (N, 12): integrators at zero."""
        return np.zeros((np.atleast_2d(state).shape[0], MEMORY_SIZE))


def design_pid(
    params: QuadParams,
    dt: float,
    kp_pos: tuple[float, float] | list[float] = (2.0, 2.0),
    ki_pos: tuple[float, float] | list[float] = (0.0, 0.0),
    kv: tuple[float, float] | list[float] = (6.0, 7.0),
    ki_vel: tuple[float, float] | list[float] = (0.1, 0.3),
    k_att: float = 12.0,
    k_yaw: float = 3.0,
    k_rate: float = 40.0,
    k_rate_yaw: float = 15.0,
    max_speed: float = 3.0,
    max_climb: float = 2.0,
    max_tilt: float = 0.35,
    pos_limit: float = 2.0,
    vel_limit: float = 2.0,
) -> PIDGains:
    """Design the cascaded PID for the model ``params`` (the ``[controller.pid]`` table).

    Parameters
    ----------
    params : QuadParams
        The controller's model of the vehicle.
    dt : float
        Controller period [s] (the law integrates at the period it runs at).
    kp_pos, ki_pos, kv, ki_vel : pair of float
        ``(horizontal, vertical)`` position P [1/s], position I [1/s^2],
        velocity P [1/s] and velocity I [1/s^2] gains; the P gains positive,
        the I gains non-negative.
    k_att, k_yaw, k_rate, k_rate_yaw : float
        Attitude P (roll and pitch, yaw) and rate P (roll and pitch, yaw)
        gains [1/s], positive.
    max_speed, max_climb : float
        Limits on the velocity reference, horizontal and vertical [m/s].
    max_tilt : float
        Tilt limit of the attitude reference, in (0, pi/2) [rad].
    pos_limit, vel_limit : float
        Clamps on the position [m s] and velocity [m] integrators.

    Returns
    -------
    PIDGains

    Raises
    ------
    ControllerDesignError
        A gain out of its range, named as its parameter (``kv[1]``, ``k_rate``).
    """
    _number("dt", dt, positive=True)
    pairs = {}
    for name, value, positive in (
        ("kp_pos", kp_pos, True),
        ("ki_pos", ki_pos, False),
        ("kv", kv, True),
        ("ki_vel", ki_vel, False),
    ):
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
            raise ControllerDesignError(f"{name}: must be 2 numbers (horizontal, vertical)")
        pairs[name] = (
            _number(f"{name}[0]", value[0], positive),
            _number(f"{name}[1]", value[1], positive),
        )
    scalars = {
        name: _number(name, value, positive=True)
        for name, value in (
            ("k_att", k_att),
            ("k_yaw", k_yaw),
            ("k_rate", k_rate),
            ("k_rate_yaw", k_rate_yaw),
            ("max_speed", max_speed),
            ("max_climb", max_climb),
            ("max_tilt", max_tilt),
            ("pos_limit", pos_limit),
            ("vel_limit", vel_limit),
        )
    }
    if not scalars["max_tilt"] < math.pi / 2:
        raise ControllerDesignError(f"max_tilt: {max_tilt:g} rad is not in (0, pi/2)")
    return PIDGains(params=params, **pairs, **scalars)  # type: ignore[arg-type]


def _number(name: str, value: object, positive: bool) -> float:
    """``value`` as a float, refused unless a finite real above (or at) zero."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ControllerDesignError(f"{name}: {value!r} is not a number")
    v = float(value)
    if not math.isfinite(v) or v < 0 or (positive and v == 0):
        raise ControllerDesignError(
            f"{name}: {v:g} is not {'positive' if positive else 'non-negative'} and finite"
        )
    return v


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def _integrate(mem, k, e, dt, saturated, limit):
    """Forward-Euler step of integrator ``mem[k]`` on error ``e``, with the anti-windup."""
    if saturated and mem[k] * e > 0.0:
        return
    mem[k] = min(max(mem[k] + dt * e, -limit), limit)


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def pid_row(gains, x, sp, mem, saturated, dt, u):
    """The cascade of the module docstring for one drone; updates ``mem`` (6,) in place."""
    m, g = gains[_MASS], gains[_G]
    sth, cth = math.sin(x[L.THETA]), math.cos(x[L.THETA])
    sph, cph = math.sin(x[L.PHI]), math.cos(x[L.PHI])
    sps, cps = math.sin(x[L.PSI]), math.cos(x[L.PSI])
    vx, vy, vz = x[L.VX], x[L.VY], x[L.VZ]
    # World velocity, eq. (5).
    px = cps * cth * vx + (-sps * cph + cps * sth * sph) * vy + (sps * sph + cps * sth * cph) * vz
    py = sps * cth * vx + (cps * cph + sps * sth * sph) * vy + (-cps * sph + sps * sth * cph) * vz
    pz = vx * sth - vy * cth * sph - vz * cth * cph
    # 1. Position P(I) to a velocity reference.
    ex = sp[L.SP_X] - x[L.X]
    ey = sp[L.SP_Y] - x[L.Y]
    ez = sp[L.SP_Z] - x[L.Z]
    vrx = gains[_KP_XY] * ex + gains[_KIP_XY] * mem[_M_POS]
    vry = gains[_KP_XY] * ey + gains[_KIP_XY] * mem[_M_POS + 1]
    vrz = gains[_KP_Z] * ez + gains[_KIP_Z] * mem[_M_POS + 2]
    speed = math.hypot(vrx, vry)
    if speed > gains[_MAX_SPEED]:
        vrx *= gains[_MAX_SPEED] / speed
        vry *= gains[_MAX_SPEED] / speed
    vrz = min(max(vrz, -gains[_MAX_CLIMB]), gains[_MAX_CLIMB])
    # 2. Velocity PI to an acceleration reference.
    evx, evy, evz = vrx - px, vry - py, vrz - pz
    ax = gains[_KV_XY] * evx + gains[_KIV_XY] * mem[_M_VEL]
    ay = gains[_KV_XY] * evy + gains[_KIV_XY] * mem[_M_VEL + 1]
    az = gains[_KV_Z] * evz + gains[_KIV_Z] * mem[_M_VEL + 2]
    # 3. Acceleration to thrust and attitude references (heading frame, tilt limited).
    hx = cps * ax + sps * ay
    hy = -sps * ax + cps * ay
    a_max = g * gains[_TAN_TILT]
    a = math.hypot(hx, hy)
    tilt_limited = a > a_max
    if tilt_limited:
        hx *= a_max / a
        hy *= a_max / a
    theta_r = math.atan(-hx / g)
    phi_r = math.atan(hy * math.cos(theta_r) / g)
    u[L.T] = m * (g + az) / (cth * cph)
    # 4. Attitude P to Euler-rate references, then body rates by the inverse of eq. (6).
    dphi = gains[_K_ATT] * (phi_r - x[L.PHI])
    dtheta = gains[_K_ATT] * (theta_r - x[L.THETA])
    dpsi = gains[_K_YAW] * wrap_angle(sp[L.SP_YAW] - x[L.PSI])
    wxr = dphi - dpsi * sth
    wyr = dtheta * cph + dpsi * sph * cth
    wzr = -dtheta * sph + dpsi * cph * cth
    # 5. Rates P to moments.
    u[L.MX] = gains[_JX] * gains[_K_RATE] * (wxr - x[L.WX])
    u[L.MY] = gains[_JY] * gains[_K_RATE] * (wyr - x[L.WY])
    u[L.MZ] = gains[_JZ] * gains[_K_RATE_YAW] * (wzr - x[L.WZ])
    # The integrators take this step's errors after the input used the old sums.
    # The horizontal ones are also held while the tilt limit cuts their output.
    held = saturated or tilt_limited
    _integrate(mem, _M_POS, ex, dt, held, gains[_POS_LIMIT])
    _integrate(mem, _M_POS + 1, ey, dt, held, gains[_POS_LIMIT])
    _integrate(mem, _M_POS + 2, ez, dt, saturated, gains[_POS_LIMIT])
    _integrate(mem, _M_VEL, evx, dt, held, gains[_VEL_LIMIT])
    _integrate(mem, _M_VEL + 1, evy, dt, held, gains[_VEL_LIMIT])
    _integrate(mem, _M_VEL + 2, evz, dt, saturated, gains[_VEL_LIMIT])


# Through the public registry, as a user's own law would be.
register_controller(NAME, law=pid_row, design=design_pid)
