"""Pydantic's validation errors as formflight's one-line key path and problem.

One wording for every way a scenario is given: a TOML file, a dict, or spec
objects built in Python (``io.schema``). Depends only on pydantic.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from pydantic import BaseModel, ValidationError

from formflight.errors import ScenarioError

_MESSAGES = {
    "extra_forbidden": "unknown key",
    "missing": "missing required key",
    "finite_number": "must be a finite number, not NaN or infinity",
}
# pydantic's tags of the event union (``io.schema.EventSpec``): in its error
# locations, not keys of the file.
_EVENT_TAGS = ("rotor_failure", "radio_failure", "wind")


def key_and_problem(exc: ValidationError, prefix: str = "") -> tuple[str, str]:
    """The key path (``drones.list[3].offset``) and the problem of pydantic's first error.

    Parameters
    ----------
    exc : ValidationError
    prefix : str
        Put before the key path (a spec class's name, for errors raised while
        building it); the path alone is ``(top level)`` when both are empty.

    Returns
    -------
    key, problem : str
        The problem says what was given and how many more problems there are.
    """
    err = exc.errors()[0]
    parts: list[str] = [prefix] if prefix else []
    loc = list(err["loc"])
    for i, part in enumerate(loc):
        if isinstance(part, int):
            parts.append(f"[{part}]")
        elif i >= 2 and loc[i - 2] == "events" and part in _EVENT_TAGS:
            continue
        else:
            parts.append(("." if parts else "") + str(part))
    key = "".join(parts) or "(top level)"
    msg = _MESSAGES.get(err["type"], err["msg"])
    if err["type"] not in ("extra_forbidden", "missing") and "input" in err:
        msg += f" (got {err['input']!r})"
    more = len(exc.errors()) - 1
    tail = f" (and {more} more problem{'s' if more > 1 else ''})" if more else ""
    return key, msg + tail


def plain_data(value: Any, keep_models: bool = False, key: str = "") -> Any:
    """``value`` as TOML's kinds of data: dicts, lists, numbers, strings and booleans.

    Tuples and numpy arrays become lists, numpy scalars Python numbers, and
    spec objects (pydantic models) the dicts of the keys they were given,
    unless ``keep_models``. Everything else is left for the schema to judge,
    so that a dict is held to the same rules as a file. The result shares no
    container with ``value``.

    Raises
    ------
    ScenarioError
        A dict key that is not a string, naming where (``key``).
    """
    if isinstance(value, BaseModel):
        if keep_models:
            return value
        return plain_data(value.model_dump(exclude_unset=True), key=key)
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise ScenarioError(f"keys are strings, not {k!r}", key=key or "(top level)")
            out[k] = plain_data(v, keep_models, f"{key}.{k}" if key else k)
        return out
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, list | tuple):
        return [plain_data(v, keep_models, f"{key}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, np.generic):
        return value.item()
    return value
