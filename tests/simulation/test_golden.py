"""Every built-in case, with either law, flies bit-for-bit as recorded in tests/data/golden.json.

The record was taken from the code before the Python-API refactor
(``python -m tests.simulation.golden``); a refactor that moves code must not
move a single bit of any logged sample. Re-record only for an intended change
of behaviour, and say why in the commit.
"""

from __future__ import annotations

import json

import pytest

from tests.simulation.golden import GOLDEN, builtin_runs, fingerprint, key

RECORDED = json.loads(GOLDEN.read_text())


def test_the_record_covers_every_built_in_case_and_nothing_else() -> None:
    assert sorted(RECORDED) == sorted(key(*run) for run in builtin_runs())


@pytest.mark.parametrize("run", builtin_runs(), ids=lambda run: key(*run))
def test_a_built_in_run_is_bit_for_bit_the_recorded_one(run: tuple[str, str, str]) -> None:
    recorded = RECORDED[key(*run)]
    now = fingerprint(*run)
    # Metrics and events first: where they differ, they say what moved.
    assert now["metrics"] == recorded["metrics"]
    assert now["events"] == recorded["events"]
    assert now["hashes"] == recorded["hashes"]
