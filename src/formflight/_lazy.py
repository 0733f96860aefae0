"""A package's names imported on first use (PEP 562): the ``__getattr__`` it exports."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Iterable, Mapping
from typing import Any


def lazy_getattr(
    package: str, homes: Mapping[str, str], modules: Iterable[str]
) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``package``.

    Each name of ``homes`` comes from the module it maps to, each of
    ``modules`` is the submodule ``package.NAME``; once imported, a name is a
    plain attribute of the package.
    """
    namespace = sys.modules[package].__dict__
    submodules = frozenset(modules)

    def __getattr__(name: str) -> Any:
        if name in homes:
            value = getattr(importlib.import_module(homes[name]), name)
        elif name in submodules:
            value = importlib.import_module(f"{package}.{name}")
        else:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        namespace[name] = value
        return value

    return __getattr__
