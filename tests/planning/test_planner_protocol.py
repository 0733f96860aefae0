"""Every built-in planner satisfies the ``Planner`` protocol, and the loop holds planners to it.

The protocol (``planning.base``) is everything ``simulation.run`` reads of a
planner: ``links`` before each tick, ``setpoints`` each tick, ``events``
after the last. mypy checks the built-ins against it where they are passed
as planners; these tests check them at run time, over every planner class
the package defines, and fly the loop's refusals and deliveries.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from collections.abc import Sequence

import numpy as np
import pytest

import formflight
import formflight.planning
from formflight.dynamics import layout as L
from formflight.errors import InvalidArgumentError
from formflight.io.scenario import Scenario, builtin_names, load_scenario
from formflight.planning.base import Inbox, Links, Planner, PlannerBase
from formflight.planning.default import default_planner
from formflight.planning.detection import DetectorSettings
from formflight.planning.hierarchy import HierarchyPlanner
from formflight.planning.landing import _Probe, landing_guidance
from formflight.planning.leaderless_reform import ReconfigurationPlanner, ReformRule
from formflight.planning.radio import ContactRules
from formflight.planning.trajectories import TrajectoryPlanner, plan_transition
from formflight.simulation.run import probe_simulator
from tests.conftest import drone, make_scenario


def start_state(scenario: Scenario) -> np.ndarray:
    state = np.zeros((scenario.n_drones, L.N_STATE))
    for i, d in enumerate(scenario.drones):
        state[i, L.POS] = d.initial_position
        state[i, L.PSI] = d.initial_yaw
    return state


def planner_classes() -> set[type]:
    """Every class in ``formflight.planning`` with a ``setpoints`` method."""
    found = set()
    for info in pkgutil.iter_modules(formflight.planning.__path__):
        module = importlib.import_module(f"formflight.planning.{info.name}")
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__ == module.__name__ and callable(getattr(cls, "setpoints", None)):
                found.add(cls)
    return found - {Planner, PlannerBase}


def built_in_planners() -> list[tuple[str, Planner, Scenario]]:
    """Each built-in scenario's own planner, and the ones flown inside or beside them."""
    out: list[tuple[str, Planner, Scenario]] = []
    for name in builtin_names():
        scenario = load_scenario(name)
        out.append((name, default_planner(scenario, probe_simulator(scenario)), scenario))
    landing = load_scenario("moving-platform-landing")
    root = next(i for i, d in enumerate(landing.drones) if d.parent is None)
    out.append(
        ("landing guidance", landing_guidance(landing, root, probe_simulator(landing)), landing)
    )
    one = make_scenario([drone("a", (0.0, 0.0, 5.0))])
    out.append(("probe", _Probe(lambda t: np.array([0.0, 0.0, 5.0, 0.0])), one))
    pair = make_scenario(PAIR)
    starts = start_state(pair)[:, L.POS]
    transition = plan_transition(starts, starts + [0.0, 1.0, 0.0], 1.0, "min_jerk", True)
    out.append(("trajectory", TrajectoryPlanner(transition), pair))
    rule = ReformRule("line", 2.0, "distance")
    names = tuple(d.id for d in pair.drones)
    leaderless = ReconfigurationPlanner(starts, rule, DetectorSettings(), ContactRules(), names)
    out.append(("leaderless reform", leaderless, pair))
    return out


@pytest.fixture(scope="module")
def planners() -> list[tuple[str, Planner, Scenario]]:
    return built_in_planners()


def test_every_planner_class_is_covered(planners: list[tuple[str, Planner, Scenario]]) -> None:
    covered = {type(p) for _, p, _ in planners}
    assert planner_classes() <= covered, planner_classes() - covered


def test_every_built_in_planner_satisfies_the_protocol(
    planners: list[tuple[str, Planner, Scenario]],
) -> None:
    for name, planner, scenario in planners:
        assert isinstance(planner, Planner), name
        n = scenario.n_drones
        planner.links.check(n)
        setpoint = planner.setpoints(Inbox(0.0, start_state(scenario)))
        assert setpoint.shape[1] == L.N_SETPOINT and setpoint.dtype == np.float64, name
        # A leader planner (landing guidance) fills only its leader's row, of N.
        assert setpoint.shape[0] == n, name
        assert isinstance(planner.events, Sequence), name


def test_a_hierarchy_takes_any_planner_as_its_leader() -> None:
    scenario = load_scenario("hierarchical-formation")
    planner = default_planner(scenario)
    assert isinstance(planner, HierarchyPlanner)


class OnlySetpoints:
    def setpoints(self, inbox: Inbox) -> np.ndarray:
        return np.zeros((inbox.n_drones, 4))


class Hold(PlannerBase):
    """Every drone holds its start; optionally with links, or a wrong shape."""

    def __init__(self, links: Links | None = None, columns: int = 4) -> None:
        if links is not None:
            self.links = links
        self.columns = columns
        self.heard: list[Inbox] = []
        self._start: np.ndarray | None = None

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        self.heard.append(inbox)
        if self._start is None:
            own = inbox.own_state
            self._start = np.column_stack([L.pos(own), own[:, L.PSI]])
        return self._start[:, : self.columns]


PAIR = [drone("a", (0.0, 0.0, 5.0)), drone("b", (2.0, 0.0, 5.0), initial_yaw=0.5)]


def test_a_planner_without_links_and_events_is_not_a_planner() -> None:
    assert not isinstance(OnlySetpoints(), Planner)
    assert isinstance(Hold(), Planner)
    with pytest.raises(InvalidArgumentError, match="planner: "):
        formflight.run(make_scenario(PAIR, duration=0.1), planner=OnlySetpoints())  # type: ignore[arg-type]


def test_setpoints_of_the_wrong_shape_are_refused() -> None:
    with pytest.raises(InvalidArgumentError, match=r"planner: setpoints: .*\(2, 4\)"):
        formflight.run(make_scenario(PAIR, duration=0.1), planner=Hold(columns=3))


def test_links_to_a_drone_that_is_not_there_are_refused() -> None:
    links = Links(np.array([0]), np.array([2]))
    with pytest.raises(InvalidArgumentError, match="links: sender"):
        formflight.run(make_scenario(PAIR, duration=0.1), planner=Hold(links))


class Climb(Hold):
    """Every drone climbs 1 cm a tick; it notes what it set."""

    def __init__(self, links: Links) -> None:
        super().__init__(links)
        self.set: list[np.ndarray] = []

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        out = super().setpoints(inbox).copy()
        out[:, 2] += 0.01 * len(self.set)
        self.set.append(out)
        return out


def test_each_link_delivers_its_senders_broadcast_of_the_tick() -> None:
    planner = Climb(Links(np.array([1]), np.array([0])))
    formflight.run(make_scenario(PAIR, duration=0.3), planner=planner)
    assert len(planner.heard) == 6
    start = np.array([[0.0, 0.0, 5.0, 0.0]])  # drone a's start pose, before its first tick
    for k, inbox in enumerate(planner.heard):
        m = inbox.messages
        assert m.size == 1
        assert (m.receiver[0], m.sender[0], m.sent_at[0]) == (1, 0, inbox.time)
        np.testing.assert_array_equal(m.state, inbox.own_state[[0]])
        flying = start if k == 0 else planner.set[k - 1][[0]]
        np.testing.assert_array_equal(m.setpoint, flying)
