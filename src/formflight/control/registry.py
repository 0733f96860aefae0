"""Control laws registered under a name, for scenarios, ``run`` and the CLI to select.

A law is a compiled per-drone function with the built-in laws' interface
(``control.base``),

    law(gains, x, sp, mem, saturated, dt, u)

and a design function ``design(model, dt, **params) -> ControllerDesign`` that
turns the controller's model of the vehicle, the controller period and the
parameters of the scenario's ``[controller.NAME]`` table into the design the
loop reads (kind, packed gains, memory size, initial memory). Registered
with ``register_controller(name, law=..., design=...)``, the name is a
``[controller] type``, a ``--controller`` and a ``run(..., controller=)``
value. The built-in laws (``lqr``, ``smc``) run in the cached compiled loop;
a registered law runs in a copy of the loop compiled for it
(``simulation.law_kernel``), once per process.
"""

from __future__ import annotations

import inspect
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numba as nb
import numpy as np

from formflight.control.base import LQR, SMC, ControllerDesign
from formflight.dynamics.params import QuadParams
from formflight.errors import ControllerDesignError, InvalidArgumentError, ScenarioError

BUILTIN = {"lqr": LQR, "smc": SMC}
# A name is a TOML bare key, so that [controller.NAME] needs no quotes.
_NAME = re.compile(r"[a-z][a-z0-9_-]*")
DesignFunction = Callable[..., ControllerDesign]
# "kp: ..." or "gains[2]: ...": a parameter (perhaps one entry of it), then the problem.
_KEY_FIRST = re.compile(r"((\w+)(?:\[\d+\])?): (.*)")


@dataclass(frozen=True)
class Registration:
    """A registered law: its name, kind code, compiled law and design function."""

    name: str
    kind: int
    law: Any
    design: DesignFunction


_REGISTRY: dict[str, Registration] = {}


def register_controller(name: str, *, law: Any, design: DesignFunction) -> int:
    """Register a control law under ``name``; returns its kind code.

    Parameters
    ----------
    name : str
        Lower-case letters, digits, ``-`` and ``_``, starting with a letter;
        not ``lqr`` or ``smc``. Registering a name again replaces its law and
        design (as re-running a notebook cell does) and keeps its kind code.
    law : numba-compiled function
        ``law(gains, x, sp, mem, saturated, dt, u)`` for one drone: ``gains``
        the design's ``packed()`` vector, ``x`` the measured state (12,) of
        eq. (7), ``sp`` the setpoint ``[x, y, z, yaw]``, ``mem`` this drone's
        memory row (updated in place), ``saturated`` whether the previous
        allocation saturated a rotor, ``dt`` the controller period [s]; it
        writes ``[T, Mx, My, Mz]`` into ``u``.
    design : callable
        ``design(model, dt, **params) -> ControllerDesign``. ``model`` is the
        controller's ``QuadParams``, ``dt`` the controller period [s],
        ``params`` the scenario's ``[controller.NAME]`` table (its keys are
        checked against the function's keyword parameters, their defaults
        apply). It returns an object with ``kind`` (this function's return
        value; ``LawDesign`` looks it up by name), ``name``,
        ``memory_size``, ``packed()`` and ``initial_memory(state)``; it
        raises ``ControllerDesignError`` with a message that starts with the
        parameter at fault (``"kp: -1 is not positive"``).

    Returns
    -------
    int
        The kind code of the law.

    Raises
    ------
    InvalidArgumentError
        A bad name, a built-in name, or a law that is not compiled by numba.

    Examples
    --------
    The cascaded PID of ``control/pid.py`` registers itself this way on import;
    registering it again keeps its kind code:

    >>> import formflight
    >>> from formflight.control import pid
    >>> kind = formflight.register_controller("pid", law=pid.pid_row, design=pid.design_pid)
    >>> kind == pid.kind_of("pid"), "pid" in formflight.controller_names()
    (True, True)
    """
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise InvalidArgumentError(
            f"controller name {name!r}: use lower-case letters, digits, '-' and '_', "
            "starting with a letter"
        )
    if name in BUILTIN:
        raise InvalidArgumentError(f"controller name {name!r} is built in; choose another")
    # Under NUMBA_DISABLE_JIT=1, njit hands back the Python function itself.
    interpreted = bool(getattr(nb.config, "DISABLE_JIT", False))
    if not hasattr(law, "py_func") and not (interpreted and callable(law)):
        raise InvalidArgumentError(
            f"controller {name!r}: law must be a numba-compiled function (numba.njit)"
        )
    if not callable(design):
        raise InvalidArgumentError(f"controller {name!r}: design must be callable")
    old = _REGISTRY.get(name)
    kind = old.kind if old else max(BUILTIN.values()) + 1 + len(_REGISTRY)
    _REGISTRY[name] = Registration(name, kind, law, design)
    return kind


def controller_names() -> tuple[str, ...]:
    """Every controller a scenario can select: the built-in ones, then the registered ones.

    Returns
    -------
    tuple of str
        ``"lqr"``, ``"smc"``, then the registered names in registration order.

    Examples
    --------
    >>> import formflight
    >>> formflight.controller_names()[:2]
    ('lqr', 'smc')
    """
    return (*BUILTIN, *_REGISTRY)


def registration(name: str) -> Registration:
    """The registered law ``name``.

    Raises
    ------
    InvalidArgumentError
        ``name`` is built in or not registered.
    """
    if name not in _REGISTRY:
        raise InvalidArgumentError(
            f"no registered control law {name!r} (registered: {', '.join(_REGISTRY) or 'none'})"
        )
    return _REGISTRY[name]


def kind_of(name: str) -> int:
    """The kind code of a built-in or registered controller."""
    return BUILTIN[name] if name in BUILTIN else registration(name).kind


def law_of_kind(kind: int) -> Any:
    """The compiled law of a registered kind code (not a built-in one)."""
    for reg in _REGISTRY.values():
        if reg.kind == kind:
            return reg.law
    raise InvalidArgumentError(f"no registered control law has kind code {kind}")


@dataclass(frozen=True, eq=False)
class LawDesign:
    """A ready-made design object for a registered law.

    Attributes
    ----------
    name : str
        The registered name (its kind code is looked up by it).
    gains : ndarray
        The flat gain vector the law reads (``packed()``).
    memory_size : int
        Entries of memory per drone.
    memory : callable, optional
        ``memory(state) -> (N, memory_size)`` for drones starting at
        ``state`` (N, 12); default zeros.
    """

    name: str
    gains: np.ndarray
    memory_size: int = 0
    memory: Callable[[np.ndarray], np.ndarray] | None = field(default=None, repr=False)

    @property
    def kind(self) -> int:
        return kind_of(self.name)

    def packed(self) -> np.ndarray:
        return np.asarray(self.gains, dtype=float)

    def initial_memory(self, state: np.ndarray) -> np.ndarray:
        state = np.atleast_2d(state)
        if self.memory is None:
            return np.zeros((state.shape[0], self.memory_size))
        return np.asarray(self.memory(state), dtype=float)


def design_registered(
    name: str,
    model: QuadParams,
    dt: float,
    params: Any = None,
    source: str | None = None,
) -> ControllerDesign:
    """Design the registered law ``name`` from its ``[controller.NAME]`` table.

    Parameters
    ----------
    name : str
    model : QuadParams
        The controller's model of the vehicle.
    dt : float
        Controller period [s].
    params : mapping, optional
        The table's keys and values; none means every default.
    source : str, optional
        What error messages start with (the scenario's file).

    Raises
    ------
    ScenarioError
        The table is not a table, names a key the design function does not
        take, or lacks one it requires: ``SOURCE: controller.NAME.KEY: ...``.
    ControllerDesignError
        The design refuses a value: ``SOURCE: controller.NAME.KEY: ...``
        (its message starts with the key).
    """
    reg = registration(name)
    table = f"controller.{name}"
    if params is None:
        params = {}
    if not isinstance(params, Mapping):
        raise ScenarioError(
            f"must be a table of {name}'s parameters, got {params!r}", source=source, key=table
        )
    accepted, required, any_key = _parameters(reg.design)
    for key in params:
        if not any_key and key not in accepted:
            raise ScenarioError(
                f"unknown parameter (expected one of: {', '.join(accepted) or 'none'})",
                source=source,
                key=f"{table}.{key}",
            )
    for key in required:
        if key not in params:
            raise ScenarioError("required parameter missing", source=source, key=f"{table}.{key}")
    try:
        design = reg.design(model, dt, **params)
    except (ControllerDesignError, TypeError, ValueError) as exc:  # the design's own checks
        text = " ".join(
            (exc.message if isinstance(exc, ControllerDesignError) else str(exc)).split()
        )
        # A message that starts with one of the table's keys is about that key.
        found = _KEY_FIRST.match(text)
        if found and found.group(2) in accepted:
            raise ControllerDesignError(
                found.group(3), source=source, key=f"{table}.{found.group(1)}"
            ) from None
        raise ControllerDesignError(text, source=source, key=table) from None
    _check_design(reg, design)
    return design


def _parameters(design: DesignFunction) -> tuple[tuple[str, ...], tuple[str, ...], bool]:
    """Keyword parameters of ``design`` after (model, dt): all, required, and **kwargs or not."""
    params = list(inspect.signature(design).parameters.values())[2:]
    kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    named = [p for p in params if p.kind in kinds]
    return (
        tuple(p.name for p in named),
        tuple(p.name for p in named if p.default is inspect.Parameter.empty),
        any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params),
    )


def _check_design(reg: Registration, design: ControllerDesign) -> None:
    """Refuse a design the compiled loop would misread (a law author's error, not a file's)."""
    what = f"controller {reg.name!r}: its design function returned"
    for attr in ("kind", "name", "memory_size", "packed", "initial_memory"):
        if not hasattr(design, attr):
            raise InvalidArgumentError(f"{what} an object without {attr!r}")
    if design.kind != reg.kind or design.name != reg.name:
        raise InvalidArgumentError(
            f"{what} kind {design.kind} and name {design.name!r}, not {reg.kind} and {reg.name!r}"
        )
    gains = design.packed()
    if not (isinstance(gains, np.ndarray) and gains.ndim == 1 and gains.dtype == np.float64):
        raise InvalidArgumentError(f"{what} packed() that is not a 1-D float64 array")
