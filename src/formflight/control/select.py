"""Design the controller a scenario asks for."""

from __future__ import annotations

import numpy as np

from formflight.control.base import ControllerDesign
from formflight.control.lqr import design_lqr_integral
from formflight.dynamics.params import QuadParams
from formflight.errors import ScenarioError
from formflight.io.schema import ControllerSpec

CONTROLLERS = ("lqr",)


def design_controller(
    spec: ControllerSpec, model: QuadParams, dt_control: float, name: str | None = None
) -> ControllerDesign:
    """Design the scenario's controller (or ``name``, overriding its ``type``) for ``model``.

    Parameters
    ----------
    spec : ControllerSpec
        The scenario's ``[controller]`` table.
    model : QuadParams
        The controller's model of the vehicle.
    dt_control : float
        Controller period [s], for a sampled-data design.
    name : str, optional
        A controller name from ``CONTROLLERS``.
    """
    name = name or spec.type
    if name == "lqr":
        lqr = spec.lqr
        q = np.concatenate([lqr.q_integral, lqr.q_state])
        dt = dt_control if lqr.design == "discrete" else None
        return design_lqr_integral(
            model,
            q,
            np.array(lqr.r),
            dt,
            lqr.integral_limit,
            integral_error=lqr.integral_error,
            model_dt=dt_control,
        )
    raise ScenarioError(f"controller: unknown controller {name!r} (choose from {CONTROLLERS})")
