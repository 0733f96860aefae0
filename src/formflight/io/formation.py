"""Drones a ``[formation]`` table generates, with the listed drones laid over them.

A ``[formation]`` that names a ``shape`` (or lists ``slots``) generates its
drones (``planning.formations``; ``docs/formations.md``). Each
``[[drones.list]]`` entry then changes one generated drone, named by its
``id``: the keys it gives replace the generated ones, the rest stay. An entry
that names no generated drone is an error, so a typo cannot add a drone.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from pydantic import ValidationError

from formflight.errors import FormflightError, ScenarioError
from formflight.io.schema import (
    DroneSpec,
    FormationSpec,
    FormationTableSpec,
    ScenarioSpec,
    VehicleSpec,
    WaypointSpec,
)
from formflight.io.validation import key_and_problem, plain_data
from formflight.planning.formations import GeneratedFormation, generate_formation

# The [formation] keys that generate drones; without a shape or slots they mean nothing.
GENERATOR_KEYS = tuple(
    name for name in FormationTableSpec.model_fields if name not in FormationSpec.model_fields
)


@dataclass(frozen=True, slots=True)
class GeneratedDrone:
    """One generated drone's table, with a listed entry's keys laid over it.

    The fields of ``io.schema.DroneSpec``, without its validation: the
    generator's values are checked by construction, a listed entry's by the
    schema, and 10,000 pydantic models would take half a second.
    """

    id: str
    parent: str | None
    offset: list[float] | None
    initial_position: list[float]
    initial_yaw: float | None = None
    waypoints: list[WaypointSpec] | None = None
    plant: VehicleSpec | None = None
    pad: list[float] | None = None


def drone_entries(
    spec: ScenarioSpec, source: str
) -> tuple[Sequence[DroneSpec | GeneratedDrone], list[str]]:
    """The drones ``spec`` resolves, each with the key path its errors name.

    Listed drones are named ``drones.list[i]``; a generated drone that no
    entry changes is named ``formation (drone ID)``.

    Raises
    ------
    ScenarioError
        No drones, a generator key without a shape, a generator rule broken,
        or an entry that names no generated drone.
    """
    form = spec.formation
    listed = [] if spec.drones is None else list(spec.drones.list)
    if form is None or not form.generates:
        if form is not None:
            _refuse_generator_keys(form, source)
        if spec.drones is None:
            raise ScenarioError("missing required key", source=source, key="drones")
        if not listed:
            raise ScenarioError(
                "needs at least one drone (or a [formation] shape that generates them)",
                source=source,
                key="drones.list",
            )
        return listed, [f"drones.list[{i}]" for i in range(len(listed))]
    gen = generated(form, spec.simulation.ground_altitude, source)
    offsets, starts = gen.offsets.tolist(), gen.initial_positions.tolist()
    entries = [
        GeneratedDrone(name, gen.parents[i], offsets[i] if gen.parents[i] else None, starts[i])
        for i, name in enumerate(gen.ids)
    ]
    keys = [f"formation (drone {name})" for name in gen.ids]
    index = {name: i for i, name in enumerate(gen.ids)}
    for j, over in enumerate(listed):
        key = f"drones.list[{j}]"
        if over.id is None:
            raise ScenarioError(
                "missing (an entry over a generated formation names the drone it changes)",
                source=source,
                key=f"{key}.id",
            )
        if over.id not in index:
            raise ScenarioError(
                f"no generated drone {over.id!r} (the formation makes {gen.ids[0]!r} to "
                f"{gen.ids[-1]!r})",
                source=source,
                key=f"{key}.id",
            )
        i = index[over.id]
        if keys[i].startswith("drones.list"):
            raise ScenarioError(
                f"drone id {over.id!r} is used twice", source=source, key=f"{key}.id"
            )
        changes = {name: getattr(over, name) for name in over.model_fields_set if name != "id"}
        entries[i] = dataclasses.replace(entries[i], **changes)
        keys[i] = key
    return entries, keys


def generated(form: FormationTableSpec, ground_altitude: float, source: str) -> GeneratedFormation:
    """The formation a ``[formation]`` table generates; errors name its keys.

    The leader starts at ``leader_start``, by default ``[0, 0, ground_altitude]``.
    """
    for name in ("count", "spacing") if form.shape is not None else ("spacing",):
        if getattr(form, name) is None:
            raise ScenarioError(
                "missing required key (a generated formation needs it)",
                source=source,
                key=f"formation.{name}",
            )
    try:
        return generate_formation(
            form.shape,
            form.count,
            form.spacing,
            slots=form.slots,
            branching=form.branching,
            levels=form.levels,
            parent_rule=form.parent_rule or "breadth_first",
            level_names=form.level_names,
            start=form.start,
            leader_start=form.leader_start or (0.0, 0.0, ground_altitude),
        )
    except FormflightError as exc:
        key = "formation" if exc.key is None else f"formation.{exc.key}"
        raise ScenarioError(exc.message, source=source, key=key) from None


def formation_drones(
    table: Mapping[str, Any] | FormationTableSpec, ground_altitude: float = 0.0
) -> list[dict[str, Any]]:
    """The ``[[drones.list]]`` tables a ``[formation]`` table generates.

    For a scenario built in Python: change or add keys (waypoints for the
    leader, a plant for one drone) and put them in the dict's ``drones.list``
    with the formation's flight settings alone.

    Parameters
    ----------
    table : mapping or FormationTableSpec
        The ``[formation]`` table, with ``shape`` (or ``slots``) and its keys.
    ground_altitude : float
        ``[simulation] ground_altitude`` [m]: where the drones start by default.

    Returns
    -------
    list of dict
        One table per drone (``id``, ``parent``, ``offset``, ``initial_position``).

    Raises
    ------
    ScenarioError
        One line naming the key, ``formation.KEY: problem``.

    Examples
    --------
    >>> tables = formation_drones({"shape": "line", "count": 3, "spacing": 1.0, "branching": 2})
    >>> [t["id"] for t in tables], tables[1]["offset"]
    (['d0', 'd1', 'd2'], [0.0, -1.0, 0.0])
    """
    if not isinstance(table, FormationTableSpec):
        try:
            table = FormationTableSpec.model_validate(plain_data(dict(table)))
        except ValidationError as exc:
            key, problem = key_and_problem(exc, prefix="formation")
            raise ScenarioError(problem, key=key) from None
    if not table.generates:
        raise ScenarioError("missing (give a shape or the slots)", key="formation.shape")
    return generated(table, ground_altitude, "").drone_tables()


def _refuse_generator_keys(form: FormationTableSpec, source: str) -> None:
    for name in GENERATOR_KEYS:
        if getattr(form, name) is not None:
            raise ScenarioError(
                "needs a shape (or slots) to generate the drones",
                source=source,
                key=f"formation.{name}",
            )
