"""Logs too large for memory: refused by a run that holds them, streamed by one that writes them.

A scenario whose logs would take over half the machine's memory is a valid
scenario: ``stream_run`` (and ``formflight run --out``, which streams large
logs) flies it in bounded memory. Only ``run``, which holds every sample,
refuses it, in one line naming ``simulation.dt_log``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import formflight
from formflight.errors import ScenarioError
from formflight.io import checks
from formflight.simulation.stream import stream_run


def test_logs_over_half_the_memory_are_refused_in_memory_and_streamed_to_a_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    scenario = formflight.load_scenario("step-response").replace(duration=1.5)
    _, need = checks.run_size(scenario)
    # A machine on which these logs are just over half the memory.
    monkeypatch.setattr(checks, "_physical_memory", lambda: 1.9 * need)
    with pytest.raises(ScenarioError, match="simulation.dt_log") as refused:
        formflight.run(scenario)
    assert "over half of the machine's" in str(refused.value)
    assert "\n" not in str(refused.value)
    streamed = stream_run(scenario, tmp_path / "big.nc", chunk_samples=8)
    assert streamed.samples == 151
    # Just under half: held in memory, and the same as the streamed file.
    monkeypatch.setattr(checks, "_physical_memory", lambda: 2.1 * need)
    held = formflight.run(scenario)
    np.testing.assert_array_equal(formflight.load(tmp_path / "big.nc").states, held.states)
