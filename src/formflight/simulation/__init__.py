"""The multi-rate simulator: ``run(scenario) -> SimResult``."""

from formflight.result import Event, SimResult
from formflight.simulation.run import run

__all__ = ["Event", "SimResult", "run"]
