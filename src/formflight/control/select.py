"""Design the controller a scenario asks for."""

from __future__ import annotations

import numpy as np

from formflight.control.base import ControllerDesign
from formflight.control.lqr import design_lqr_integral
from formflight.control.smc import design_smc_pd
from formflight.dynamics.params import QuadParams
from formflight.errors import ScenarioError
from formflight.io.schema import ControllerSpec

CONTROLLERS = ("lqr", "smc")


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
        Controller period [s], for a sampled-data design (LQR-I) and the
        discretisation of the lead compensator (SMC-PD).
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
    if name == "smc":
        smc = spec.smc
        return design_smc_pd(
            model,
            dt_control,
            kp=smc.kp,
            kd=smc.kd,
            max_tilt=smc.max_tilt,
            lead=smc.lead,
            lead_zero=smc.lead_zero,
            lead_pole=smc.lead_pole,
            c=np.array(smc.c),
            k=np.array(smc.k),
            beta=np.array(smc.beta),
        )
    raise ScenarioError(f"controller: unknown controller {name!r} (choose from {CONTROLLERS})")
