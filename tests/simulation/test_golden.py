"""Every built-in case, with either law, flies bit-for-bit as recorded in tests/data/golden.json.

The record was taken from the code before the Python-API refactor
(``python -m tests.simulation.golden``); a refactor that moves code must not
move a single bit of any logged sample. Re-record only for an intended change
of behaviour, and say why in the commit.

The last bits of a run depend on the CPU (numpy's vectorised sine and cosine,
fused multiply-adds) and on the library versions, so the hashes are compared
where those are the recorded ones; elsewhere the metrics and event times must
agree to 1e-9 relative, which still catches any change of the logic.
"""

from __future__ import annotations

import json

import pytest

from tests.simulation.golden import GOLDEN, builtin_runs, fingerprint, key, platform

RECORDED = json.loads(GOLDEN.read_text())
RECORDED_PLATFORM = RECORDED.pop("platform")
SAME_PLATFORM = platform() == RECORDED_PLATFORM


def test_the_record_covers_every_built_in_case_and_nothing_else() -> None:
    assert sorted(RECORDED) == sorted(key(*run) for run in builtin_runs())


@pytest.mark.parametrize("run", builtin_runs(), ids=lambda run: key(*run))
def test_a_built_in_run_is_bit_for_bit_the_recorded_one(run: tuple[str, str, str]) -> None:
    recorded = RECORDED[key(*run)]
    now = fingerprint(*run)
    if not SAME_PLATFORM:
        for part in ("metrics", "events"):
            got, want = _leaves(now[part]), _leaves(recorded[part])
            assert [k for k, _ in got] == [k for k, _ in want]
            for (where, a), (_, b) in zip(got, want, strict=True):
                if isinstance(a, float) and isinstance(b, float):
                    assert a == pytest.approx(b, rel=1e-9, abs=1e-12), where
                else:
                    assert a == b, where
        return
    # Metrics and events first: where they differ, they say what moved.
    assert now["metrics"] == recorded["metrics"]
    assert now["events"] == recorded["events"]
    assert now["hashes"] == recorded["hashes"]


def _leaves(value: object, where: str = "") -> list[tuple[str, object]]:
    """(path, leaf) of a JSON value, ints written as floats where the JSON has them."""
    if isinstance(value, dict):
        return [leaf for k in sorted(value) for leaf in _leaves(value[k], f"{where}.{k}")]
    if isinstance(value, list):
        return [leaf for i, v in enumerate(value) for leaf in _leaves(v, f"{where}[{i}]")]
    return [(where, value)]
