"""The quadcopter: parameters, nonlinear and linear models, mixers.

The names below import on first use (PEP 562): ``dynamics.layout`` and
``dynamics.params``, which a result file needs, are plain numpy, while the
model and mixer compile with numba, which reading a result must not load.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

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


def __getattr__(name: str) -> Any:
    """Import a name or a module of the package on first use."""
    if name in _HOMES:
        value = getattr(importlib.import_module(_HOMES[name]), name)
    elif name in _MODULES:
        value = importlib.import_module(f"formflight.dynamics.{name}")
    else:
        raise AttributeError(f"module 'formflight.dynamics' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*__all__, *_MODULES])
