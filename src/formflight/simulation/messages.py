"""The scenario's links as the message layer reads them: ``[communication]`` resolved.

``link_settings(scenario)`` gives ``planning.radio.LinkSettings``: each drone's send
period and first send, the parameters of any link, and the radio failures. Without a
``[communication]`` table and without radio failures, links are perfect.

Overrides (docs/communication.md): ``[[communication.drones]]`` sets the links those
drones send on (and their send period), later entries over earlier ones;
``[[communication.links]]`` sets the links between two drones, over everything else.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from formflight.planning.radio import LinkParams, LinkSettings

if TYPE_CHECKING:
    from formflight.io.scenario import Scenario

_SCALARS = ("delay", "jitter", "loss", "range", "range_soft")
_BURST = ("p_bad", "p_good", "loss_good", "loss_bad")
_NO_BURST = {"p_bad": 0.0, "p_good": 1.0, "loss_good": 0.0, "loss_bad": 0.0}


def _fields(table: Any, base: bool) -> dict[str, float]:
    """The link keys ``table`` sets, as LinkParams fields (all of them for the base table)."""
    given = table.model_fields_set if not base else set(_SCALARS) | {"burst"}
    out: dict[str, float] = {}
    for name in _SCALARS:
        if name in given:
            value = getattr(table, name)
            out[name] = np.inf if value is None else float(value)
    if "burst" in given:
        burst = table.burst
        out |= _NO_BURST if burst is None else {k: float(getattr(burst, k)) for k in _BURST}
    return out


def link_settings(scenario: Scenario) -> LinkSettings:
    """The message layer's settings for ``scenario`` (perfect without ``[communication]``)."""
    n = scenario.n_drones
    dt = scenario.simulation.dt_planner
    comm = scenario.communication
    if comm is None and not scenario.radio_failures:
        return LinkSettings.ideal(n, dt)
    index = {d.id: i for i, d in enumerate(scenario.drones)}
    sends = np.full(n, np.inf)
    hears = np.full(n, np.inf)
    for f in scenario.radio_failures:
        if f.mode in ("send", "both"):
            sends[f.drone] = min(sends[f.drone], f.time)
        if f.mode in ("receive", "both"):
            hears[f.drone] = min(hears[f.drone], f.time)
    if comm is None:
        return LinkSettings(
            np.full(n, dt), np.zeros(n), send_fails=sends, receive_fails=hears, seed=scenario.seed
        )
    # Per sending drone: the table's values, then each [[communication.drones]] entry.
    base = _fields(comm, base=True)
    per_drone = {name: np.full(n, value) for name, value in base.items()}
    period = np.full(n, dt if comm.send_period is None else comm.send_period)
    delays = [base["delay"] + base["jitter"]]
    for entry in comm.drones:
        rows = [index[i] for i in entry.ids]
        for name, value in _fields(entry, base=False).items():
            per_drone[name][rows] = value
        if entry.send_period is not None:
            period[rows] = entry.send_period
    delays += list(per_drone["delay"] + per_drone["jitter"])
    # Per link: [[communication.links]] entries by key receiver * n + sender.
    pair_keys: list[int] = []
    pair_values: list[dict[str, float]] = []
    for link in comm.links:
        a, b = index[link.sender], index[link.receiver]
        given = _fields(link, base=False)
        for s, r in [(a, b), (b, a)] if link.both_ways else [(a, b)]:
            pair_keys.append(r * n + s)
            pair_values.append(given)
            full = {name: float(per_drone[name][s]) for name in per_drone} | given
            delays.append(full["delay"] + full["jitter"])
    keys = np.array(pair_keys, dtype=np.int64)

    def resolve(sender: np.ndarray, receiver: np.ndarray) -> LinkParams:
        values = {name: per_drone[name][sender].copy() for name in per_drone}
        if keys.size:
            key = receiver.astype(np.int64) * n + sender
            for k, given in zip(keys, pair_values, strict=True):  # few: written by hand
                hit = key == k
                for name, value in given.items():
                    values[name][hit] = value
        values["range_soft"] = np.minimum(values["range_soft"], values["range"])
        return LinkParams(**values)

    rng = np.random.default_rng([scenario.seed, 0xF1A5E])
    phase = rng.uniform(0.0, 1.0, n) * (period - dt) if comm.desync else np.zeros(n)
    return LinkSettings(
        send_period=period,
        send_phase=phase,
        resolve=resolve,
        max_delay=float(max(delays)),
        send_fails=sends,
        receive_fails=hears,
        seed=scenario.seed,
    )
