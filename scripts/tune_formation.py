"""Tune LQR-I and SMC-PD for the hierarchical formation under one specification.

Specification (the same for both controllers): on the nominal case, the
fastest swarm settling time (the last drone to settle within 2 % of its
final move after the leader's last step) such that

- no drone overshoots by more than 2 % (settles without oscillation),
- no collision, no crash, every drone settles,

and in the mismatch and disturbance cases too there is no collision and no
crash and every drone ends within 0.25 m of its slot (it flies the mission;
a steady offset under wind is allowed, and reported).

Fairness: each controller gets the same budget, a 3 x 3 x 3 grid that scales
three of its gains by 1/3, 1 and 3 around its defaults. Run:

    .venv/bin/python scripts/tune_formation.py lqr
    .venv/bin/python scripts/tune_formation.py smc

and paste the printed table into the scenario's [controller.*] section.
"""

from __future__ import annotations

import itertools
import sys

import numpy as np

from formflight.errors import DivergenceError
from formflight.io.scenario import Scenario, load_scenario
from formflight.io.schema import LQRSpec, SMCSpec
from formflight.metrics import summarize
from formflight.simulation import run

SCENARIO = "hierarchical-formation"
SCALES = (1 / 3, 1.0, 3.0)
MAX_OVERSHOOT_PCT = 2.0

# The three gains each controller tunes, as (field, how a scale applies).
KNOBS = {
    "lqr": ("q_integral", "q_velocity", "q_position"),
    "smc": ("kp", "kd", "k"),
}


def _lqr_variant(spec, knob: str, scale: float):
    if knob == "q_integral":
        return spec.model_copy(update={"q_integral": [v * scale for v in spec.q_integral]})
    q = list(spec.q_state)
    rows = range(0, 3) if knob == "q_velocity" else range(9, 12)
    for i in rows:
        q[i] *= scale
    return spec.model_copy(update={"q_state": q})


def _smc_variant(spec, knob: str, scale: float):
    value = getattr(spec, knob)
    new = [v * scale for v in value] if isinstance(value, list) else value * scale
    return spec.model_copy(update={knob: new})


def candidate(sc: Scenario, controller: str, scales: tuple[float, ...]) -> Scenario:
    """The scenario with the controller's three knobs scaled from formflight's defaults.

    The grid always starts from the schema defaults, not from gains already in
    the scenario file, so a rerun does not give one controller a second round.
    """
    ctrl = sc.controller
    spec = {"lqr": LQRSpec, "smc": SMCSpec}[controller]()
    variant = _lqr_variant if controller == "lqr" else _smc_variant
    for knob, scale in zip(KNOBS[controller], scales, strict=True):
        spec = variant(spec, knob, scale)
    new = ctrl.model_copy(update={controller: spec, "type": controller})
    return sc.replace(controller=new)


def score(sc: Scenario) -> tuple[bool, float, float]:
    """(meets the specification, swarm settling time [s], max overshoot [%])."""
    try:
        m = summarize(run(sc)).swarm
    except DivergenceError:
        return False, np.inf, np.inf
    settle = m.settling_time_s
    ok = (
        m.collisions == 0
        and m.crashed == 0
        and np.isfinite(settle)
        and m.max_overshoot_pct <= MAX_OVERSHOOT_PCT
    )
    return ok, settle, m.max_overshoot_pct


def _flies(sc: Scenario) -> bool:
    """No collision, no crash, every drone within 0.25 m of its final setpoint."""
    try:
        m = summarize(run(sc)).swarm
    except DivergenceError:
        return False
    return m.collisions == 0 and m.crashed == 0 and m.max_final_error_m < 0.25


def main(controller: str) -> None:
    nominal = load_scenario(SCENARIO)
    others = [load_scenario(SCENARIO, c) for c in ("mismatch", "disturbance")]
    best = None
    for scales in itertools.product(SCALES, repeat=3):
        ok, settle, over = score(candidate(nominal, controller, scales))
        if ok:
            ok = all(_flies(candidate(o, controller, scales)) for o in others)
        tag = "ok " if ok else "-- "
        print(f"{tag}{dict(zip(KNOBS[controller], scales, strict=True))}: "
              f"settle {settle:.2f} s, overshoot {over:.2f} %")  # fmt: skip
        if ok and (best is None or settle < best[0]):
            best = (settle, scales)
    if best is None:
        print("no candidate meets the specification")
        return
    chosen = candidate(nominal, controller, best[1])
    spec = getattr(chosen.controller, controller)
    print(f"\nbest: settle {best[0]:.2f} s with scales {best[1]}")
    print(f"[controller.{controller}]")
    for key, value in spec.model_dump().items():
        text = f"{key} = {value!r}".replace("'", '"')
        print(text.replace("True", "true").replace("False", "false"))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "lqr")
