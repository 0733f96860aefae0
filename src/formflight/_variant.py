"""Compile a module's jitted functions again with some of the functions they call swapped.

A user's control law runs inside the compiled loop at full speed only if the
loop is compiled with it: numba fixes a called function at compile time, and
it cannot cache a function that takes another jitted function as an
argument. So the loop's own Python functions (each dispatcher's ``py_func``)
are rebuilt over a copy of their module's globals in which the swapped names
point at the replacements, and compiled with the original options, uncached
or cached under a name of their own (numba keys a cache entry by the source
file, the function's name and its bytecode, all of which a copy shares with
its original). The original functions, and their cache, are left
untouched; no source is copied.
"""

from __future__ import annotations

import types
from collections.abc import Mapping
from typing import Any

# numba is imported inside the functions: a module that imports it at its top
# counts as compiled code for the cache key (``_cache``), and this one is not.


def jitted_functions(namespace: Mapping[str, Any]) -> dict[str, Any]:
    """The jitted functions defined in the module whose globals are ``namespace``."""
    from numba.core.registry import CPUDispatcher

    return {
        name: obj
        for name, obj in namespace.items()
        if isinstance(obj, CPUDispatcher) and obj.py_func.__globals__ is namespace
    }


def callers_of(namespace: Mapping[str, Any], names: set[str]) -> set[str]:
    """The module's jitted functions that reach one of ``names``, directly or through others.

    A function's reach is the global names its code reads (``co_names``, a
    superset of what it calls), closed over the module's own jitted functions.
    """
    uses = {n: set(f.py_func.__code__.co_names) for n, f in jitted_functions(namespace).items()}
    reached: set[str] = set()
    targets = set(names)
    while True:
        new = {n for n, used in uses.items() if n not in reached and used & targets}
        if not new:
            return reached
        reached |= new
        targets |= new


def rebuild(
    namespace: Mapping[str, Any], replacements: Mapping[str, Any], cache_tag: str | None = None
) -> dict[str, Any]:
    """Copies of the jitted functions that reach a replaced name, compiled lazily.

    Parameters
    ----------
    namespace : mapping
        A module's globals (``vars(module)``); not changed.
    replacements : mapping of str to jitted function
        Global name to the function the copies call in its place.
    cache_tag : str, optional
        Given, the copies are cached on disk under their original's name with
        ``.<cache_tag>`` appended, so the tag must change whenever the
        replacements' code does (numba keys a cache entry by the source
        file, the function's name and its bytecode, which a copy shares with
        its original). None compiles them uncached.

    Returns
    -------
    dict of str to jitted function
        Every function of the module that reaches a replaced name, by name,
        each compiled (on its first call) with the original's target options
        (parallel, fastmath, inline ...). Their globals are a snapshot of
        ``namespace`` with the replacements and the copies in it.
    """
    import numba as nb

    originals = jitted_functions(namespace)
    affected = callers_of(namespace, set(replacements))
    glb = dict(namespace)
    glb.update(replacements)
    for name in sorted(affected):
        f = originals[name].py_func
        copy = types.FunctionType(f.__code__, glb, f.__name__, f.__defaults__, f.__closure__)
        copy.__qualname__ = f.__qualname__ + ("" if cache_tag is None else f".{cache_tag}")
        copy.__doc__ = f.__doc__
        options = dict(originals[name].targetoptions)
        options.pop("nopython", None)  # njit sets it, and warns when it is given again
        glb[name] = nb.njit(cache=cache_tag is not None, **options)(copy)
    return {name: glb[name] for name in affected}
