"""Your own controller: a designed object passed to ``run``, and a law registered by name."""

from __future__ import annotations

import numpy as np
import pytest

from formflight.control.lqr import design_lqr_integral, lqr_row
from formflight.control.registry import kind_of, register_controller
from formflight.errors import ControllerDesignError, InvalidArgumentError, ScenarioError
from formflight.io.scenario import load_scenario, parse_scenario
from formflight.simulation.run import run
from tests.conftest import scenario_text

DRONES = """
[[drones.list]]
id = "a"
initial_position = [0.0, 0.0, 5.0]
waypoints = [{ time = 0.2, position = [1.0, -0.5, 5.5] }]

[[drones.list]]
id = "b"
initial_position = [2.0, 0.0, 5.0]
waypoints = [{ time = 0.2, position = [3.0, 0.5, 4.5] }]
"""
# Weights of our own, not the defaults.
Q_INTEGRAL = [3.0, 3.0, 5.0]
Q_STATE = [5.0, 5.0, 8.0, 0.2, 0.2, 0.1, 50.0, 50.0, 2.0, 20.0, 20.0, 15.0]
R = [2.0, 200.0, 200.0, 250.0]
LQR_TABLE = f"""
[controller.lqr]
q_integral = {Q_INTEGRAL}
q_state = {Q_STATE}
r = {R}
integral_limit = 10.0
"""
ARRAYS = ("states", "setpoints", "inputs", "rotor_thrusts")


def _assert_same_flight(a, b) -> None:
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(a.status, b.status)


def test_designed_lqr_object_flies_like_the_same_weights_in_the_file() -> None:
    in_file = run(parse_scenario(scenario_text(DRONES, duration=2.0, extra=LQR_TABLE)))
    defaults = parse_scenario(scenario_text(DRONES, duration=2.0))
    sim = defaults.simulation
    # What [controller.lqr] means, written out: the discrete design at the
    # controller period with the reference model (the schema's defaults).
    design = design_lqr_integral(
        defaults.model,
        np.concatenate([Q_INTEGRAL, Q_STATE]),
        np.array(R),
        dt=sim.dt_control,
        integral_limit=10.0,
        integral_error="reference_model",
        model_dt=sim.dt_control,
    )
    as_object = run(defaults, controller=design)
    _assert_same_flight(in_file, as_object)
    assert as_object.controller == "lqr"
    # And the defaults fly differently, so the object was what flew.
    assert not np.array_equal(run(defaults).states, as_object.states)


class _CopyOfLQR:
    """The built-in LQR-I gains under another name: a registered law that is lqr_row itself."""

    def __init__(self, gains) -> None:
        self._gains = gains
        self.name = "lqr-copy"
        self.memory_size = gains.memory_size

    @property
    def kind(self) -> int:
        return kind_of("lqr-copy")

    def packed(self) -> np.ndarray:
        return self._gains.packed()

    def initial_memory(self, state: np.ndarray) -> np.ndarray:
        return self._gains.initial_memory(state)


def _design_copy(model, dt):
    return _CopyOfLQR(
        design_lqr_integral(
            model, np.concatenate([[10.0] * 3, Q_STATE]), np.array(R), dt, 20.0,
            integral_error="reference_model", model_dt=dt,
        )
    )  # fmt: skip


register_controller("lqr-copy", law=lqr_row, design=_design_copy)


@pytest.mark.parametrize("plant", ["nonlinear", "linear"])
def test_registered_law_runs_in_a_loop_compiled_like_the_builtin(plant: str) -> None:
    # The recompiled loop is the kernel's own code: with lqr_row registered
    # under another name it flies bit for bit like the built-in LQR-I.
    extra = f"[controller.lqr]\nq_state = {Q_STATE}\nr = {R}\n"
    sc = parse_scenario(scenario_text(DRONES, duration=1.0, plant=plant, extra=extra))
    builtin = run(sc)
    copy = run(sc, controller="lqr-copy")
    assert copy.controller == "lqr-copy" and builtin.controller == "lqr"
    _assert_same_flight(builtin, copy)


def test_scenario_selects_a_registered_law_by_type() -> None:
    extra = '[controller]\ntype = "pid"\n[controller.pid]\nkv = [4.0, 5.0]\n'
    sc = parse_scenario(scenario_text(DRONES, duration=3.0, extra=extra))
    result = run(sc)
    assert result.controller == "pid"
    final = result.positions[-1]
    np.testing.assert_allclose(final, [[1.0, -0.5, 5.5], [3.0, 0.5, 4.5]], atol=0.05)
    # The table travels with the result's scenario text, and loads back.
    again = parse_scenario(result.scenario_text)
    assert again.controller.type == "pid"
    assert again.controller.model_extra == {"pid": {"kv": [4.0, 5.0]}}


@pytest.mark.parametrize(
    "extra, error, message",
    [
        ('[controller]\ntype = "nope"\n', ScenarioError,
         "<t>: controller.type: unknown controller 'nope'"),
        ("[controller.nope]\nkp = 1.0\n", ScenarioError,
         "<t>: controller.nope: no controller 'nope'"),
        ('[controller]\ntype = "pid"\n[controller.pid]\nkp_pos = [1.0, 0.0]\n',
         ControllerDesignError, "<t>: controller.pid.kp_pos[1]: 0 is not positive and finite"),
        ("[controller.pid]\nkpos = 1.0\n", ScenarioError,
         "<t>: controller.pid.kpos: unknown parameter (expected one of: kp_pos, "),
    ],
)  # fmt: skip
def test_bad_controller_tables_are_refused_on_loading(
    extra: str, error: type, message: str
) -> None:
    with pytest.raises(error) as info:
        parse_scenario(scenario_text(DRONES, extra=extra), "<t>")
    text = str(info.value)
    assert text.startswith(message) and "\n" not in text


def test_unknown_controller_override_is_one_line() -> None:
    with pytest.raises(ScenarioError) as info:
        run(load_scenario("step-response"), controller="nope")
    text = str(info.value)
    assert "unknown controller 'nope'" in text and "pid" in text and "\n" not in text


def test_a_design_object_of_the_wrong_memory_size_is_refused() -> None:
    sc = parse_scenario(scenario_text(DRONES, duration=1.0))
    design = _design_copy(sc.model, sc.simulation.dt_control)
    design.memory_size = 3
    with pytest.raises(InvalidArgumentError):
        run(sc, controller=design)
