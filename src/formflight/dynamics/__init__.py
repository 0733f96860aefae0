"""The quadcopter: parameters, nonlinear and linear models, mixers.

The names below import on first use (PEP 562): ``dynamics.layout`` and
``dynamics.params``, which a result file needs, are plain numpy, while the
model and mixer compile with numba, which reading a result must not load.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from formflight._lazy import lazy_getattr as _lazy_getattr

_HOMES = {
    "QuadParams": "formflight.dynamics.params",
    "allocate": "formflight.dynamics.mixer",
    "linearize": "formflight.dynamics.linear",
    "mixer_matrix": "formflight.dynamics.mixer",
    "position_output": "formflight.dynamics.linear",
    "state_derivative": "formflight.dynamics.model",
}

__all__ = [
    "QuadParams",
    "allocate",
    "linearize",
    "mixer_matrix",
    "position_output",
    "state_derivative",
]

if TYPE_CHECKING:
    from formflight.dynamics.linear import linearize, position_output
    from formflight.dynamics.mixer import allocate, mixer_matrix
    from formflight.dynamics.model import state_derivative
    from formflight.dynamics.params import QuadParams


_MODULES = ("deck", "layout", "linear", "mixer", "model", "params")


__getattr__ = _lazy_getattr(__name__, _HOMES, _MODULES)


def __dir__() -> list[str]:
    return sorted([*__all__, *_MODULES])
