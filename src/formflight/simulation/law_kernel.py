"""The compiled loop for a registered control law.

``kernel``'s loops dispatch on the built-in laws' kind codes and are cached
on disk. For a registered law the same functions are compiled again with
``control_row`` replaced by a call of that law (``control.laws.dispatch_to``,
``_variant.rebuild``): the loop's source is the kernel's own, and the law is
inlined or called as a built-in one is. Compiling the loop takes minutes (the
cost is in docs/control.md), once per law and plant (and serial or
parallel loop). A law declared with ``numba.njit(cache=True)`` has its loop
cached too, on numba's own terms: the entry is keyed by the bytes of the file
that defines the law (the kernel's side is covered by formflight's keyed
cache folder, ``_cache``), so an edit to a function the law calls in another
file is not seen, as with numba's own cache. Other laws' loops compile in
every process that flies them.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import os
from typing import Any

from formflight import _variant
from formflight.control.laws import dispatch_to
from formflight.control.registry import BUILTIN, law_of_kind
from formflight.simulation import kernel as K


def cache_tag(law: Any) -> str | None:
    """The name tag of ``law``'s cached loop, or None where the loop must not be cached."""
    from numba.core.caching import NullCache

    cache = getattr(law, "_cache", None)
    if cache is None or isinstance(cache, NullCache):
        return None  # the law itself is not cached (numba.njit without cache=True)
    try:
        path = inspect.getfile(law.py_func)
        with open(path, "rb") as f:
            source = f.read()
    except (OSError, TypeError):
        return None  # defined where no file holds it (a notebook cell, a string)
    h = hashlib.sha256()
    for part in (law.py_func.__module__, law.py_func.__qualname__, os.path.abspath(path)):
        h.update(str(part).encode() + b"\0")
    h.update(source)
    return "law_" + h.hexdigest()[:16]


@functools.cache
def loops_for(law: Any) -> dict[tuple[int, bool], Any]:
    """``kernel.LOOPS`` recompiled with ``law`` as the controller (lazily, on first call)."""
    rebuilt = _variant.rebuild(vars(K), {"control_row": dispatch_to(law)}, cache_tag(law))
    return {key: rebuilt[loop.py_func.__name__] for key, loop in K.LOOPS.items()}


def loops_for_kind(kind: int) -> dict[tuple[int, bool], Any] | None:
    """The loops for a design's kind code: None (the kernel's own) for a built-in law."""
    if kind in BUILTIN.values():
        return None
    return loops_for(law_of_kind(kind))
