"""Design the controller a scenario asks for."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from formflight.control.base import ControllerDesign
from formflight.control.lqr import N_INTEGRAL, design_lqr_integral
from formflight.control.registry import BUILTIN, controller_names, design_registered, registration
from formflight.control.smc import design_smc_pd
from formflight.dynamics import layout as L
from formflight.dynamics.params import QuadParams
from formflight.errors import ControllerDesignError, ScenarioError
from formflight.io.schema import ControllerSpec

if TYPE_CHECKING:  # io.scenario is above control; only its type is needed here
    from formflight.io.scenario import Scenario

# The built-in controllers; ``control.registry.controller_names()`` adds the registered ones.
CONTROLLERS = tuple(BUILTIN)
# The LQR weights as the scenario file names them, q's diagonal then r's.
LQR_WEIGHT_NAMES = (
    *(f"q_integral[{i}]" for i in range(N_INTEGRAL)),
    *(f"q_state[{i}]" for i in range(L.N_STATE)),
    *(f"r[{j}]" for j in range(L.N_INPUT)),
)


def design_controller(
    spec: ControllerSpec,
    model: QuadParams,
    dt_control: float,
    name: str | None = None,
    source: str | None = None,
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
        discretisation of the lead compensator (SMC-PD); the LQR-I loop is
        checked for stability at it.
    name : str, optional
        ``"lqr"``, ``"smc"`` or a registered law's name (``control.registry``),
        whose parameters are the table ``[controller.NAME]``.
    source : str, optional
        The scenario's file, to start error messages with.

    Raises
    ------
    ControllerDesignError
        The table's settings give no controller, or an LQR-I loop that is
        not stable at ``dt_control``; one line, ``SOURCE: controller.lqr:
        ...`` or ``SOURCE: controller.smc.KEY: ...`` (``controller.NAME.KEY``
        for a registered law).
    ScenarioError
        An unknown controller name, or a registered law's table with a key
        its design does not take (``control.registry.design_registered``).
    """
    name = name or spec.type
    head = f"{source}: " if source else ""
    if name == "lqr":
        lqr = spec.lqr
        q = np.concatenate([lqr.q_integral, lqr.q_state])
        dt = dt_control if lqr.design == "discrete" else None
        try:
            return design_lqr_integral(
                model,
                q,
                np.array(lqr.r),
                dt,
                lqr.integral_limit,
                integral_error=lqr.integral_error,
                model_dt=dt_control,
                weight_names=LQR_WEIGHT_NAMES,
            )
        except ControllerDesignError as exc:
            raise ControllerDesignError(f"{head}controller.lqr: {exc}") from None
    if name == "smc":
        smc = spec.smc
        try:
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
        except ControllerDesignError as exc:
            # Its messages start with the parameter, which is the table's key
            # but for the period, which is the simulation's.
            text = str(exc)
            if text.startswith("dt:"):
                raise ControllerDesignError(f"{head}simulation.dt_control{text[2:]}") from None
            raise ControllerDesignError(f"{head}controller.smc.{text}") from None
    if name in controller_names():
        params = (spec.model_extra or {}).get(name)
        return design_registered(name, model, dt_control, params, source or None)
    key = "controller" if name != spec.type else "controller.type"
    raise ScenarioError(
        f"unknown controller {name!r} (choose from {', '.join(controller_names())})",
        source=source or None,
        key=key,
    )


def check_controller(
    scenario: Scenario, names: Sequence[str] | None = None, where: str | None = None
) -> None:
    """Design each of the scenario's controllers once, so a bad table is refused on loading.

    Cheap (a Riccati solution and a 15 x 15 eigenvalue problem for LQR-I),
    and before any simulation. By default the built-in tables are checked,
    since ``--controller`` can pick either, and so are the scenario's
    ``type`` and every registered law it has a ``[controller.NAME]`` table
    for; a table under ``[controller]`` that names no registered law is
    refused. (Other registered laws are designed when a run picks them.)

    Parameters
    ----------
    scenario : Scenario
    names : sequence of str, optional
        Controllers to design (built-in or registered names).
    where : str, optional
        What error messages start with; default the scenario's ``source``
        (give ``"FILE: cases.NAME"`` for a case).

    Raises
    ------
    ControllerDesignError, ScenarioError
        As ``design_controller``.
    """
    where = scenario.source if where is None else where
    tables = tuple(scenario.controller.model_extra or {})
    for table in tables:
        if table not in controller_names() or table in BUILTIN:
            raise ScenarioError(
                f"no controller {table!r} is registered (registered: "
                f"{', '.join(controller_names())}); a table under [controller] holds the "
                "parameters of a registered law",
                source=where or None,
                key=f"controller.{table}",
            )
    if names is None:
        names = tuple(dict.fromkeys((*BUILTIN, scenario.controller.type, *tables)))
    spec = scenario.controller.model_dump_json()
    for name in names:
        # A registration's identity is in the key: registering a name again
        # (a notebook cell run twice) may change what its table means.
        token = id(registration(name)) if name in controller_names() and name not in BUILTIN else 0
        _check_once(spec, scenario.model, scenario.simulation.dt_control, name, where, token)


@functools.lru_cache(maxsize=256)
def _check_once(
    spec: str, model: QuadParams, dt_control: float, name: str, where: str, token: int
) -> None:
    """``design_controller`` for one table, remembered: a file's cases and every reload of
    a result's scenario share it, and a design depends on nothing else. Errors are not kept."""
    design_controller(ControllerSpec.model_validate_json(spec), model, dt_control, name, where)
