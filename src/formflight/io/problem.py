"""Reconfiguration problem files (JSON) for ``formflight reconfigure``.

``{"positions": [[x, y, z], ...], "slots": [[x, y, z], ...], "failed": [i, ...]}``:
drone positions and the slots of the new formation [m], and optionally the
indices (into ``positions``) of the drones that failed. Points may be given
in 2-D (``[x, y]``), meaning z = 0. No two slots may be at the same place.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from formflight.errors import InputFileError

# Beyond this size squared distances overflow float64 (see planning._sets).
_MAX_COORDINATE = 1e150
Point = Annotated[list[float], Field(min_length=2, max_length=3)]


class _ProblemSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)

    positions: Annotated[list[Point], Field(min_length=1)]
    slots: Annotated[list[Point], Field(min_length=1)]
    failed: list[Annotated[int, Field(ge=0)]] = []


@dataclass(frozen=True)
class ReconfigurationProblem:
    """Where the drones are, which failed, and the slots to fill.

    Attributes
    ----------
    positions : ndarray (n, 3) [m]
    slots : ndarray (m, 3) [m]
    failed : tuple of int
        Indices into ``positions`` of the drones that are out.
    """

    positions: np.ndarray
    slots: np.ndarray
    failed: tuple[int, ...]

    @property
    def survivors(self) -> np.ndarray:
        """Indices of the drones still flying ``(n - k,)``."""
        return np.setdiff1d(np.arange(self.positions.shape[0]), self.failed)


def _points(rows: list[list[float]]) -> np.ndarray:
    return np.array([[*r, 0.0] if len(r) == 2 else r for r in rows], dtype=float)


def load_problem(path: str | Path) -> ReconfigurationProblem:
    """Read and check a problem file; errors are one line naming the file and the key."""
    path = Path(path)
    try:
        raw = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputFileError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{path}: cannot read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise InputFileError(f"{path}: JSON syntax error: {exc}") from None
    try:
        spec = _ProblemSpec.model_validate(raw)
    except ValidationError as exc:
        err = exc.errors()[0]
        key = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in err["loc"]).replace(
            ".[", "["
        )
        raise InputFileError(f"{path}: {key or '(top level)'}: {err['msg']}") from None
    for name, rows in (("positions", spec.positions), ("slots", spec.slots)):
        for i, row in enumerate(rows):
            for k, value in enumerate(row):
                if abs(value) > _MAX_COORDINATE:
                    raise InputFileError(
                        f"{path}: {name}[{i}][{k}]: {value:g} m is beyond "
                        f"{_MAX_COORDINATE:g} m in size"
                    )
    positions, slots = _points(spec.positions), _points(spec.slots)
    n = positions.shape[0]
    bad = [i for i in spec.failed if i >= n]
    if bad:
        raise InputFileError(f"{path}: failed: index {bad[0]} is not a drone (there are {n})")
    if len(set(spec.failed)) != len(spec.failed):
        raise InputFileError(f"{path}: failed: an index is listed twice")
    survivors = n - len(spec.failed)
    if survivors == 0:
        raise InputFileError(f"{path}: failed: every drone failed; nothing to reconfigure")
    if slots.shape[0] < survivors:
        raise InputFileError(
            f"{path}: slots: {slots.shape[0]} slots for {survivors} surviving drones"
        )
    _, first, count = np.unique(slots, axis=0, return_index=True, return_counts=True)
    if np.any(count > 1):
        i = int(first[np.argmax(count > 1)])
        j = int(np.flatnonzero(np.all(slots == slots[i], axis=1))[1])
        raise InputFileError(f"{path}: slots[{j}]: at the same place as slots[{i}]")
    return ReconfigurationProblem(positions, slots, tuple(spec.failed))
