"""formflight: distributed formation control of UAV swarms.

The short tour::

    import formflight
    scenario = formflight.load_scenario("step-response")   # a built-in name or a path
    result = formflight.run(scenario)                       # a SimResult
    metrics = formflight.summarize(result)                  # per drone and swarm
    formflight.save(result, "result.nc")
    again = formflight.load("result.nc")
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from formflight._cache import use_keyed_cache as _use_keyed_cache
from formflight._version import __version__

# First of all: numba fixes a compiled function's cache folder when it decorates
# it, and that folder must be keyed by the sources it inlines (see _cache).
_use_keyed_cache()

if TYPE_CHECKING:
    from formflight.io.scenario import Scenario
    from formflight.metrics.summary import Metrics
    from formflight.result import SimResult

__all__ = ["__version__", "load", "load_scenario", "run", "save", "summarize"]


# The functions import on first use, so `import formflight` stays light.
def load_scenario(name_or_path: str | Path) -> Scenario:
    """Read and validate a scenario file or built-in (see ``io.scenario.load_scenario``)."""
    from formflight.io.scenario import load_scenario as _load_scenario

    return _load_scenario(name_or_path)


def run(scenario: Scenario, controller: str | None = None) -> SimResult:
    """Simulate a scenario (see ``simulation.run``)."""
    from formflight.simulation.run import run as _run

    return _run(scenario, controller=controller)


def summarize(result: SimResult) -> Metrics:
    """Per-drone and swarm metrics of a result (see ``metrics.summarize``)."""
    from formflight.metrics.summary import summarize as _summarize

    return _summarize(result)


def save(result: SimResult, path: str | Path) -> Path:
    """Write a result as netCDF, atomically (see ``io.results.save``)."""
    from formflight.io.results import save as _save

    return _save(result, path)


def load(path: str | Path) -> SimResult:
    """Read a result file (see ``io.results.load``)."""
    from formflight.io.results import load as _load

    return _load(path)
