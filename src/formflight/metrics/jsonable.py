"""Metrics as JSON-ready dicts: JSON has no NaN or infinity, so those become None."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from typing import Any


def json_ready(obj: Any) -> dict[str, Any]:
    """The fields of a dataclass instance, or a dict's items, with non-finite floats as None."""
    items: Iterable[tuple[str, Any]] = (
        obj.items()
        if isinstance(obj, dict)
        else ((f.name, getattr(obj, f.name)) for f in dataclasses.fields(obj))
    )
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in items}
