"""Registering a control law: names, one-line errors for its table, and the array API."""

from __future__ import annotations

import numba as nb
import numpy as np
import pytest

import formflight.control.pid  # noqa: F401  (registers "pid")
from formflight.control import apply
from formflight.control.registry import (
    LawDesign,
    controller_names,
    design_registered,
    kind_of,
    register_controller,
)
from formflight.dynamics import layout as L
from formflight.dynamics.params import QuadParams
from formflight.errors import ControllerDesignError, InvalidArgumentError, ScenarioError


@nb.njit(cache=False)
def _altitude_p(gains, x, sp, mem, saturated, dt, u):
    """A toy law: thrust from the altitude error, a step counter in memory."""
    u[0] = gains[0] + gains[1] * (sp[2] - x[L.Z])
    u[1] = u[2] = u[3] = 0.0
    mem[0] += dt


def _design_altitude_p(model: QuadParams, dt: float, kz: float = 2.0, *, required: float):
    if kz <= 0:
        raise ControllerDesignError(f"kz: {kz:g} is not positive")
    return LawDesign("toy-altitude", np.array([model.hover_thrust, kz]), memory_size=1)


register_controller("toy-altitude", law=_altitude_p, design=_design_altitude_p)


def test_registered_names_and_kinds() -> None:
    names = controller_names()
    assert names[:2] == ("lqr", "smc") and {"pid", "toy-altitude"} <= set(names)
    kinds = [kind_of(n) for n in names]
    assert kinds[:2] == [0, 1] and len(set(kinds)) == len(kinds)
    # Registering again keeps the kind code.
    before = kind_of("toy-altitude")
    assert register_controller("toy-altitude", law=_altitude_p, design=_design_altitude_p) == before


@pytest.mark.parametrize(
    "name, law, message",
    [
        ("lqr", _altitude_p, "controller name 'lqr' is built in; choose another"),
        ("Bad Name", _altitude_p, "controller name 'Bad Name': use lower-case letters"),
        ("plain", _altitude_p.py_func, "controller 'plain': law must be a numba-compiled"),
    ],
)
def test_register_refuses(name: str, law: object, message: str) -> None:
    with pytest.raises(InvalidArgumentError) as info:
        register_controller(name, law=law, design=_design_altitude_p)
    assert str(info.value).startswith(message) and "\n" not in str(info.value)


@pytest.mark.parametrize(
    "name, params, error, message",
    [
        ("toy-altitude", {"required": 1.0, "kq": 1.0}, ScenarioError,
         "f.toml: controller.toy-altitude.kq: unknown parameter (expected one of: kz, required)"),
        ("toy-altitude", {}, ScenarioError,
         "f.toml: controller.toy-altitude.required: required parameter missing"),
        ("toy-altitude", {"required": 1.0, "kz": -1.0}, ControllerDesignError,
         "f.toml: controller.toy-altitude.kz: -1 is not positive"),
        ("toy-altitude", 3, ScenarioError,
         "f.toml: controller.toy-altitude: must be a table of toy-altitude's parameters, got 3"),
        ("pid", {"kv": [1.0, -2.0]}, ControllerDesignError,
         "f.toml: controller.pid.kv[1]: -2 is not positive and finite"),
        ("pid", {"kv": [1.0]}, ControllerDesignError,
         "f.toml: controller.pid.kv: must be 2 numbers (horizontal, vertical)"),
        ("pid", {"k_att": "fast"}, ControllerDesignError,
         "f.toml: controller.pid.k_att: 'fast' is not a number"),
        ("pid", {"max_tilt": 2.0}, ControllerDesignError,
         "f.toml: controller.pid.max_tilt: 2 rad is not in (0, pi/2)"),
    ],
)  # fmt: skip
def test_table_errors_are_one_line_naming_the_key(
    name: str, params: object, error: type, message: str
) -> None:
    with pytest.raises(error) as info:
        design_registered(name, QuadParams(), 0.005, params, "f.toml")
    assert str(info.value) == message


def test_unknown_law_is_one_line() -> None:
    with pytest.raises(InvalidArgumentError) as info:
        design_registered("nope", QuadParams(), 0.005)
    text = str(info.value)
    assert text.startswith("no registered control law 'nope' (registered: ") and "\n" not in text


def test_apply_runs_a_registered_law_like_its_python_function() -> None:
    # The compiled law over a swarm (apply) against the law's own Python source, row by row.
    design = design_registered("toy-altitude", QuadParams(), 0.005, {"required": 0.0, "kz": 3.0})
    rng = np.random.default_rng(1)
    x = rng.normal(size=(5, L.N_STATE))
    sp = rng.normal(size=(5, 4))
    mem0 = design.initial_memory(x)
    u, mem = apply(design, x, sp, mem0, 0.005)
    expected_u = np.empty((5, 4))
    expected_mem = mem0.copy()
    for i in range(5):
        _altitude_p.py_func(design.packed(), x[i], sp[i], expected_mem[i], False, 0.005,
                            expected_u[i])  # fmt: skip
    np.testing.assert_array_equal(u, expected_u)
    np.testing.assert_array_equal(mem, expected_mem)
    assert not mem0.any()  # apply leaves its memory argument alone
