"""The ``[communication]`` table and radio_failure events: every rule gives one line naming
the key, a scenario with overrides is written and read back equal, and the overrides resolve
into the message layer's links as docs/communication.md says."""

from __future__ import annotations

import copy
import typing
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w

from formflight import scenario_from_dict
from formflight.errors import ScenarioError
from formflight.io.scenario import parse_scenario
from formflight.io.schema import EventSpec
from formflight.planning.radio import ContactRules
from formflight.simulation.messages import link_settings
from tests.conftest import RATES
from tests.io.scenario_equal import scenario_differences
from tests.processes import formflight

IDS = ["A", "B", "C", "D"]
DT = RATES["dt_planner"]


def _tables(communication: dict[str, Any] | None = None, events: list | None = None) -> dict:
    """Four free drones hovering 1 m apart for 2 s, with the given table and events."""
    tables: dict[str, Any] = {
        "schema_version": 1,
        "name": "links",
        "duration": 2.0,
        "seed": 5,
        "simulation": dict(RATES),
        "drones": {
            "list": [
                {"id": name, "initial_position": [float(i), 0.0, 3.0]} for i, name in enumerate(IDS)
            ]
        },
    }
    if communication is not None:
        tables["communication"] = communication
    if events:
        tables["events"] = events
    return tables


def _error(tables: dict, source: str = "f.toml") -> str:
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(tables, source=source)
    return str(err.value)


# -- the cross-key rules of io.scenario._communication ---------------------------------

SHORT = "is shorter than the planner period 0.05 s (a drone sends at most once per planner tick)"
SILENT = "or every drone is declared silent between two packets"
SOFT = "needs a range, and must be shorter than it"


@pytest.mark.parametrize(
    ("table", "message"),
    [
        # A drone sends at most once per planner tick.
        ({"send_period": 0.02}, f"communication.send_period: 0.02 s {SHORT}"),
        (
            {"drones": [{"ids": ["A"]}, {"ids": ["B"], "send_period": 0.049}]},
            f"communication.drones[1].send_period: 0.049 s {SHORT}",
        ),
        # The heartbeat timeout exceeds every send period, the table's and the drones'.
        (
            {"heartbeat_timeout": 0.05},
            "communication.heartbeat_timeout: 0.05 s must exceed the longest send period "
            f"(0.05 s), {SILENT}",
        ),
        (
            {"send_period": 0.5},
            "communication.heartbeat_timeout: 0.5 s must exceed the longest send period "
            f"(0.5 s), {SILENT}",
        ),
        (
            {"heartbeat_timeout": 1.0, "drones": [{"ids": ["C"], "send_period": 1.2}]},
            "communication.heartbeat_timeout: 1.0 s must exceed the longest send period "
            f"(1.2 s), {SILENT}",
        ),
        # extrapolate_for <= hold_after <= land_after.
        (
            {"extrapolate_for": 1.5},
            "communication.extrapolate_for: extrapolate_for (1.5 s) <= hold_after (1.0 s) "
            "<= land_after (3.0 s) expected",
        ),
        (
            {"hold_after": 4.0},
            "communication.hold_after: extrapolate_for (0.3 s) <= hold_after (4.0 s) "
            "<= land_after (3.0 s) expected",
        ),
        # range_soft needs a range in the same table, and lies below it.
        ({"range_soft": 5.0}, f"communication.range_soft: {SOFT}"),
        ({"range": 5.0, "range_soft": 5.0}, f"communication.range_soft: {SOFT}"),
        (
            {"range": 10.0, "drones": [{"ids": ["A"], "range_soft": 3.0}]},
            f"communication.drones[0].range_soft: {SOFT}",
        ),
        (
            {"links": [{"sender": "A", "receiver": "B", "range": 4.0, "range_soft": 6.0}]},
            f"communication.links[0].range_soft: {SOFT}",
        ),
        # Overrides name drones that exist, and a link joins two.
        (
            {"drones": [{"ids": ["A", "Z"]}]},
            "communication.drones[0].ids[1]: no drone with id 'Z'",
        ),
        (
            {"links": [{"sender": "A", "receiver": "B"}, {"sender": "Z", "receiver": "B"}]},
            "communication.links[1].sender: no drone with id 'Z'",
        ),
        (
            {"links": [{"sender": "A", "receiver": "Y"}]},
            "communication.links[0].receiver: no drone with id 'Y'",
        ),
        (
            {"links": [{"sender": "C", "receiver": "C"}]},
            "communication.links[0]: a drone needs no link to itself",
        ),
    ],
)
def test_a_cross_key_rule_names_its_key(table: dict[str, Any], message: str) -> None:
    assert _error(_tables(table)) == f"f.toml: {message}"


def test_the_rules_accept_their_edges() -> None:
    # Each bound is inclusive where the rule says so: a send period of exactly the
    # planner's, the three contact times equal, range_soft just below range.
    ok = {
        "send_period": DT,
        "extrapolate_for": 1.0,
        "hold_after": 1.0,
        "land_after": 1.0,
        "range": 10.0,
        "range_soft": 9.999,
        "drones": [{"ids": ["A"], "send_period": 0.45}],
    }
    assert scenario_from_dict(_tables(ok)).communication is not None


# -- the schema's bounds ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"loss": 1.5}, "communication.loss: Input should be less than or equal to 1 (got 1.5)"),
        (
            {"delay": -1.0},
            "communication.delay: Input should be greater than or equal to 0 (got -1.0)",
        ),
        (
            {"jitter": float("nan")},
            "communication.jitter: must be a finite number, not NaN or infinity (got nan)",
        ),
        ({"range": 0.0}, "communication.range: Input should be greater than 0 (got 0.0)"),
        (
            {"send_period": 0.0},
            "communication.send_period: Input should be greater than 0 (got 0.0)",
        ),
        (
            {"land_after": 0.0},
            "communication.land_after: Input should be greater than 0 (got 0.0)",
        ),
        (
            {"hold_after": -0.1},
            "communication.hold_after: Input should be greater than or equal to 0 (got -0.1)",
        ),
        (
            {"burst": {"p_bad": 0.1, "p_good": 0.0}},
            "communication.burst.p_good: Input should be greater than 0 (got 0.0)",
        ),
        ({"burst": {"p_good": 0.5}}, "communication.burst.p_bad: missing required key"),
        (
            {"burst": {"p_bad": 0.1, "p_good": 0.5, "loss_bad": 1.1}},
            "communication.burst.loss_bad: Input should be less than or equal to 1 (got 1.1)",
        ),
        ({"colour": 1}, "communication.colour: unknown key"),
        (
            {"desync": "yes"},
            "communication.desync: Input should be a valid boolean (got 'yes')",
        ),
        (
            {"drones": [{"ids": []}]},
            "communication.drones[0].ids: List should have at least 1 item after validation, "
            "not 0 (got [])",
        ),
        (
            {"drones": [{"ids": ["A"], "loss": 2.0}]},
            "communication.drones[0].loss: Input should be less than or equal to 1 (got 2.0)",
        ),
        ({"drones": [{"loss": 0.1}]}, "communication.drones[0].ids: missing required key"),
        (
            {"drones": [{"ids": ["A"], "both_ways": True}]},
            "communication.drones[0].both_ways: unknown key",
        ),
        ({"links": [{"sender": "A"}]}, "communication.links[0].receiver: missing required key"),
        (
            {"links": [{"sender": "A", "receiver": "B", "both_ways": "no"}]},
            "communication.links[0].both_ways: Input should be a valid boolean (got 'no')",
        ),
        (
            {"links": [{"sender": "A", "receiver": "B", "send_period": 0.1}]},
            "communication.links[0].send_period: unknown key",
        ),
    ],
)
def test_a_bad_value_names_its_key(table: dict[str, Any], message: str) -> None:
    assert _error(_tables(table)) == f"f.toml: {message}"


# -- radio_failure events -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("event", "message"),
    [
        ({"time": 1.0, "drone": "Z"}, "events[0].drone: no drone with id 'Z'"),
        (
            {"time": 2.0, "drone": "A"},
            "events[0].time: 2 s is not before the end of the run (duration 2 s)",
        ),
        (
            {"time": 1.0, "drone": "A", "mode": "deaf"},
            "events[0].mode: Input should be 'both', 'send' or 'receive' (got 'deaf')",
        ),
        ({"drone": "A"}, "events[0].time: missing required key"),
        (
            {"time": -1.0, "drone": "A"},
            "events[0].time: Input should be greater than or equal to 0 (got -1.0)",
        ),
        ({"time": 1.0, "drone": "A", "rotor": 1}, "events[0].rotor: unknown key"),
    ],
)
def test_a_bad_radio_failure_names_its_key(event: dict[str, Any], message: str) -> None:
    tables = _tables(events=[{"type": "radio_failure", **event}])
    assert _error(tables) == f"f.toml: {message}"


def _event_types() -> list[str]:
    """The ``type`` of every event the schema knows."""
    union = typing.get_args(EventSpec)[0]
    return [typing.get_args(m.model_fields["type"].annotation)[0] for m in typing.get_args(union)]


@pytest.mark.parametrize("kind", _event_types())
def test_an_events_key_path_is_the_files_whatever_its_type(kind: str) -> None:
    # pydantic's error location holds the union's tag, which is no key of the file.
    message = _error(_tables(events=[{"type": kind, "colour": 1}]))
    assert message.startswith("f.toml: events[0].") and f".{kind}." not in message


# -- the command line -------------------------------------------------------------------


def test_run_on_a_bad_communication_table_is_one_line_naming_file_and_key(
    tmp_path: Path,
) -> None:
    path = tmp_path / "bad-links.toml"
    path.write_text(tomli_w.dumps(_tables({"drones": [{"ids": ["A", "Z"]}]})))
    out = tmp_path / "out"
    res = formflight("run", str(path), "--out", str(out))
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert lines == [
        f"formflight: error: {path}: communication.drones[0].ids[1]: no drone with id 'Z'"
    ]
    assert not out.exists()


# -- written and read back, and resolved --------------------------------------------------

COMMUNICATION: dict[str, Any] = {
    "send_period": 0.1,
    "desync": False,
    "delay": 0.01,
    "jitter": 0.02,
    "loss": 0.1,
    "range": 100.0,
    "range_soft": 60.0,
    "heartbeat_timeout": 0.5,
    "extrapolate_for": 0.2,
    "hold_after": 0.8,
    "land_after": 2.5,
    "land_speed": 0.4,
    "neighbour_radius": 2.5,
    "drones": [
        {
            "ids": ["A", "B"],
            "loss": 0.3,
            "send_period": 0.2,
            "burst": {"p_bad": 0.1, "p_good": 0.5},
        },
        {"ids": ["B"], "delay": 0.05, "range": 40.0},
    ],
    "links": [
        {"sender": "A", "receiver": "C", "loss": 0.9, "jitter": 0.1},
        {"sender": "B", "receiver": "D", "delay": 0.2, "both_ways": False},
    ],
}
RADIO_FAILURES = [
    {"type": "radio_failure", "time": 1.0, "drone": "B", "mode": "send"},
    {"type": "radio_failure", "time": 0.8, "drone": "B"},  # both, earlier: it wins
    {"type": "radio_failure", "time": 1.5, "drone": "C", "mode": "receive"},
    {"type": "radio_failure", "time": 1.2, "drone": "D", "mode": "both"},
]


def _scenario() -> Any:
    return scenario_from_dict(_tables(copy.deepcopy(COMMUNICATION), RADIO_FAILURES))


def test_a_communication_table_with_overrides_and_radio_failures_loads_back_equal() -> None:
    sc = _scenario()
    assert [(f.time, f.drone, f.mode) for f in sc.radio_failures] == [
        (1.0, 1, "send"), (0.8, 1, "both"), (1.5, 2, "receive"), (1.2, 3, "both"),
    ]  # fmt: skip
    back = parse_scenario(sc.to_toml(), "written.toml")
    assert scenario_differences(sc, back) == []
    assert back.communication == sc.communication
    # The overrides are written with only the keys they gave.
    written = back.to_dict()["communication"]
    assert written["drones"][1] == {"ids": ["B"], "delay": 0.05, "range": 40.0}
    assert written["links"][1] == {"sender": "B", "receiver": "D", "delay": 0.2, "both_ways": False}


# Every link's parameters, by hand from docs/communication.md: the table's values, then each
# [[communication.drones]] entry for the links its drones send on (later over earlier),
# then [[communication.links]] (both ways unless both_ways = false), each changing only the
# keys it gives. A range_soft beyond a link's range is its range.
BASE = {"delay": 0.01, "jitter": 0.02, "loss": 0.1, "range": 100.0, "range_soft": 60.0,
        "p_bad": 0.0, "p_good": 1.0, "loss_good": 0.0, "loss_bad": 0.0}  # fmt: skip
SENDS = {
    "A": {"loss": 0.3, "p_bad": 0.1, "p_good": 0.5, "loss_bad": 1.0},
    "B": {"loss": 0.3, "p_bad": 0.1, "p_good": 0.5, "loss_bad": 1.0, "delay": 0.05,
          "range": 40.0, "range_soft": 40.0},
}  # fmt: skip
LINKS = {
    ("A", "C"): {"loss": 0.9, "jitter": 0.1},
    ("C", "A"): {"loss": 0.9, "jitter": 0.1},
    ("B", "D"): {"delay": 0.2},
}


def test_overrides_resolve_into_the_links_as_documented() -> None:
    settings = link_settings(_scenario())
    pairs = [(s, r) for s in IDS for r in IDS if s != r]
    sender = np.array([IDS.index(s) for s, _ in pairs])
    receiver = np.array([IDS.index(r) for _, r in pairs])
    got = settings.resolve(sender, receiver)
    for k, (s, r) in enumerate(pairs):
        want = {**BASE, **SENDS.get(s, {}), **LINKS.get((s, r), {})}
        have = {name: float(getattr(got, name)[k]) for name in want}
        assert have == want, f"{s} -> {r}"
    np.testing.assert_array_equal(settings.send_period, [0.2, 0.2, 0.1, 0.1])
    np.testing.assert_array_equal(settings.send_phase, [0.0, 0.0, 0.0, 0.0])  # desync false
    # The longest delay plus jitter of any link: B -> D, 0.2 + 0.02.
    assert settings.max_delay == pytest.approx(0.22, abs=1e-15)
    # Radio failures: the earliest of each drone's, by mode.
    inf = np.inf
    np.testing.assert_array_equal(settings.send_fails, [inf, 0.8, inf, 1.2])
    np.testing.assert_array_equal(settings.receive_fails, [inf, 0.8, 1.5, 1.2])
    assert settings.seed == 5 and not settings.perfect
    r = ContactRules.of(_scenario().communication)
    assert (r.extrapolate_for, r.hold_after, r.land_after, r.land_speed) == (0.2, 0.8, 2.5, 0.4)
    assert (r.heartbeat_timeout, r.neighbour_radius) == (0.5, 2.5)


def test_desync_puts_each_first_packet_within_its_first_period() -> None:
    table = {**copy.deepcopy(COMMUNICATION), "desync": True}
    a = link_settings(scenario_from_dict(_tables(table)))
    b = link_settings(scenario_from_dict(_tables(table)))
    # Sent at planner ticks, a packet due after period - dt would slip into the next period.
    assert np.all(a.send_phase >= 0.0) and np.all(a.send_phase <= a.send_period - DT + 1e-12)
    assert np.all(a.send_phase > 0.0)  # drawn, not all zero
    np.testing.assert_array_equal(a.send_phase, b.send_phase)  # from the scenario's seed


def test_without_a_table_links_are_perfect_and_a_radio_failure_alone_makes_them_real() -> None:
    plain = link_settings(scenario_from_dict(_tables()))
    assert plain.perfect
    failing = link_settings(scenario_from_dict(_tables(events=RADIO_FAILURES[2:3])))
    assert not failing.perfect
    np.testing.assert_array_equal(failing.send_period, [DT] * 4)
    np.testing.assert_array_equal(failing.receive_fails, [np.inf, np.inf, 1.5, np.inf])
    np.testing.assert_array_equal(failing.send_fails, [np.inf] * 4)
    got = failing.resolve(np.array([0, 1]), np.array([2, 3]))
    assert np.all(got.loss == 0.0) and np.all(got.delay == 0.0) and np.all(np.isinf(got.range))
