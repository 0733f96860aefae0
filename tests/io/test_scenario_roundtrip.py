"""Any scenario, written as TOML (``to_toml``) or as tables (``to_dict``), loads back equal;
and a dict and the file written from it are the same scenario."""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import tomli_w
from hypothesis import HealthCheck, given, settings

from formflight.io.scenario import Scenario, parse_scenario, scenario_from_dict
from tests.io.scenario_equal import scenario_differences
from tests.io.scenario_strategies import scenario_tables

# make test tries this many generated scenarios; FORMFLIGHT_ROUNDTRIP_EXAMPLES tries more.
EXAMPLES = int(os.environ.get("FORMFLIGHT_ROUNDTRIP_EXAMPLES", "150"))


def _as_read_back(back: Scenario, sc: Scenario) -> Scenario:
    """``back`` with ``sc``'s case names: a written scenario is one case, the one chosen."""
    return dataclasses.replace(back, case=sc.case, cases=sc.cases)


@settings(
    max_examples=EXAMPLES,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(tables=scenario_tables())
def test_generated_scenarios_and_every_case_load_back_equal(tables: dict[str, Any]) -> None:
    text = tomli_w.dumps(tables)
    for case in ("nominal", *tables.get("cases", {})):
        sc = scenario_from_dict(tables, case=case)
        assert sc.case == case
        # The dict and its file are the same scenario.
        assert scenario_differences(sc, parse_scenario(text, "f.toml", case)) == []
        # Written as TOML, or as tables, it loads back equal.
        written = parse_scenario(sc.to_toml(), "written.toml")
        assert written.cases == ("nominal",)
        assert scenario_differences(sc, _as_read_back(written, sc)) == []
        again = scenario_from_dict(sc.to_dict())
        assert scenario_differences(sc, _as_read_back(again, sc)) == []
