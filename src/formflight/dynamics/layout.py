"""The one layout table of the state, input and parameter vectors.

Every index into a state ``(N, 12)``, an input ``(N, 4)`` or a packed
parameter row lives here, so no other module slices by number.

State, eq. (7) of the thesis::

    x = [vx, vy, vz, wx, wy, wz, theta, phi, psi, x, y, z]

=========  ======================  =====================================
name       slice                   meaning [unit; frame]
=========  ======================  =====================================
vel_body   0:3  (VX, VY, VZ)       linear velocity [m/s; body, fwd-right-down]
rate_body  3:6  (WX, WY, WZ)       angular rate [rad/s; body]
attitude   6:9  (THETA, PHI, PSI)  pitch, roll, yaw [rad]
pos        9:12 (X, Y, Z)          position [m; world, z up]
=========  ======================  =====================================

Input, eq. (8): ``u = [T, Mx, My, Mz]`` [N, N*m, N*m, N*m].
"""

from __future__ import annotations

import numpy as np

N_STATE = 12
N_INPUT = 4
N_ROTOR = 4

# State indices, eq. (7). Module-level ints so numba folds them as constants.
VX, VY, VZ = 0, 1, 2
WX, WY, WZ = 3, 4, 5
THETA, PHI, PSI = 6, 7, 8
X, Y, Z = 9, 10, 11

VEL_BODY = slice(VX, VZ + 1)
RATE_BODY = slice(WX, WZ + 1)
ATTITUDE = slice(THETA, PSI + 1)
POS = slice(X, Z + 1)

STATE_NAMES = ("vx", "vy", "vz", "wx", "wy", "wz", "theta", "phi", "psi", "x", "y", "z")
STATE_UNITS = ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s", "rad", "rad", "rad", "m", "m", "m")

# Input indices, eq. (8).
T, MX, MY, MZ = 0, 1, 2, 3
INPUT_NAMES = ("T", "Mx", "My", "Mz")

# Setpoint row: position [m; world] and yaw [rad].
SP_X, SP_Y, SP_Z, SP_YAW = 0, 1, 2, 3
N_SETPOINT = 4

# Packed parameter row (see dynamics.params.QuadParams.as_array). The last
# five are derived: reciprocals of mass and inertias (the compiled plant
# multiplies; a division costs as much as the rest of a stage) and the
# gyroscopic coefficient (k_wT / k_MT) J_mp of eq. (2).
P_G, P_ARM, P_MASS, P_JX, P_JY, P_JZ, P_KMT, P_JMP, P_KWT, P_TMAX = range(10)
P_INV_MASS, P_INV_JX, P_INV_JY, P_INV_JZ, P_GYRO = range(10, 15)
N_PARAM = 15


def vel_body(state: np.ndarray) -> np.ndarray:
    """Body-frame linear velocity ``(..., 3)`` [m/s], a view."""
    return state[..., VEL_BODY]


def rate_body(state: np.ndarray) -> np.ndarray:
    """Body angular rates ``(..., 3)`` [rad/s], a view."""
    return state[..., RATE_BODY]


def attitude(state: np.ndarray) -> np.ndarray:
    """Pitch, roll, yaw ``(..., 3)`` [rad], a view."""
    return state[..., ATTITUDE]


def pos(state: np.ndarray) -> np.ndarray:
    """World position ``(..., 3)`` [m, z up], a view."""
    return state[..., POS]
