"""The quadcopter: parameters, nonlinear and linear models, mixers."""

from formflight.dynamics.linear import linearize, position_output
from formflight.dynamics.mixer import allocate, mixer_matrix
from formflight.dynamics.model import state_derivative
from formflight.dynamics.params import QuadParams

__all__ = [
    "QuadParams",
    "allocate",
    "linearize",
    "mixer_matrix",
    "position_output",
    "state_derivative",
]
