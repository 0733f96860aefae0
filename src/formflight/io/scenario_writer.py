"""A resolved ``Scenario`` written back as scenario TOML that loads back equal.

The writer is the inverse of ``io.scenario``'s resolver: every value the
simulator reads is written explicitly (each drone's own waypoints, plant and
events by drone id), so the text a result carries is the scenario that was
run, whatever was changed in Python before the run. Comments and layering
(``[drones.defaults]``, ``[cases.NAME]``) of the original file are not kept;
the case run is written as the file itself.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import tomli_w

from formflight.dynamics.params import QuadParams
from formflight.io.schema import SCHEMA_VERSION

if TYPE_CHECKING:
    from formflight.dynamics.deck import Deck
    from formflight.io.scenario import DroneSetup, Scenario


def scenario_dict(sc: Scenario) -> dict[str, Any]:
    """The scenario as the plain tables and values of a scenario file."""
    ids = [d.id for d in sc.drones]
    out: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "name": sc.name,
        "description": sc.description,
        "duration": sc.duration,
        "seed": sc.seed,
        "simulation": sc.simulation.model_dump(),
        "vehicle": dataclasses.asdict(sc.model),
        "controller": sc.controller.model_dump(),
        "sensor_noise": sc.noise.model_dump(),
        "mismatch": sc.mismatch.model_dump(),
        "metrics": sc.metrics.model_dump(exclude_none=True),
    }
    for key, spec in (
        ("formation", sc.formation),
        ("failure_detection", sc.failure_detection),
        ("landing", sc.landing),
    ):
        if spec is not None:
            out[key] = spec.model_dump()
    if sc.communication is not None:
        out["communication"] = _communication(sc)
    if sc.deck is not None:
        out["deck"] = _deck(sc.deck)
    out["drones"] = {"list": [_drone(d, sc.model) for d in sc.drones]}
    events: list[dict[str, Any]] = [
        {"type": "rotor_failure", "time": f.time, "drone": ids[f.drone], "rotor": f.rotor + 1}
        for f in sc.rotor_failures
    ]
    events += [
        {"type": "radio_failure", "time": f.time, "drone": ids[f.drone], "mode": f.mode}
        for f in sc.radio_failures
    ]
    everyone = tuple(range(sc.n_drones))
    for w in sc.winds:
        event: dict[str, Any] = {
            "type": "wind",
            "start": w.start,
            "end": w.end,
            "shape": w.shape,
            "force": list(w.force),
            "drones": "all" if w.drones == everyone else [ids[i] for i in w.drones],
        }
        if w.random:
            event |= {
                "strength_scale": list(w.strength_scale),
                "heading_spread": w.heading_spread,
                "start_jitter": w.start_jitter,
            }
        events.append(event)
    if events:
        out["events"] = events
    return out


def to_toml(sc: Scenario) -> str:
    """The scenario as scenario-file text (``parse_scenario`` reads it back equal)."""
    origin = f"from {sc.source}" if sc.source else "from Python"
    head = f"# Scenario {sc.name!r} ({sc.case} case), written by formflight {origin}.\n"
    return head + tomli_w.dumps(scenario_dict(sc))


def _drone(d: DroneSetup, model: QuadParams) -> dict[str, Any]:
    out: dict[str, Any] = {
        "id": d.id,
        "initial_position": d.initial_position.tolist(),
        "initial_yaw": d.initial_yaw,
    }
    if d.parent is not None:
        out["parent"] = d.parent
    if d.offset is not None:
        out["offset"] = d.offset.tolist()
    if d.pad is not None:
        out["pad"] = d.pad.tolist()
    if d.parent is None:
        # A follower's setpoints come from its parent; the file may not list any.
        out["waypoints"] = [
            {"time": float(t), "position": sp[:3].tolist(), "yaw": float(sp[3])}
            for t, sp in zip(d.waypoint_times, d.waypoint_setpoints, strict=True)
        ]
    plant = {
        f.name: getattr(d.plant, f.name)
        for f in dataclasses.fields(QuadParams)
        if getattr(d.plant, f.name) != getattr(model, f.name)
    }
    if plant:
        out["plant"] = plant
    return out


def _communication(sc: Scenario) -> dict[str, Any]:
    comm = sc.communication
    assert comm is not None
    out = comm.model_dump(exclude_none=True, exclude={"drones", "links"})
    # An override holds only the keys it changes: write just those.
    out["drones"] = [d.model_dump(exclude_unset=True, exclude_none=True) for d in comm.drones]
    out["links"] = [d.model_dump(exclude_unset=True, exclude_none=True) for d in comm.links]
    return out


def _deck(deck: Deck) -> dict[str, Any]:
    return {
        "position": list(deck.position),
        "velocity": list(deck.velocity),
        "size": [deck.length, deck.width],
        "heave": {
            "amplitude": deck.heave_amplitude,
            "frequency": deck.heave_frequency,
            "phase": deck.heave_phase,
        },
        "sway": {
            "amplitude": deck.sway_amplitude,
            "frequency": deck.sway_frequency,
            "phase": deck.sway_phase,
        },
    }
