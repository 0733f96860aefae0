"""The project's own exceptions; the CLI turns each into one line and exit status 2."""


class FormflightError(Exception):
    """Base class of every error formflight raises on purpose."""


class ScenarioError(FormflightError):
    """A scenario file is missing, malformed or invalid.

    The message names the file, the key path and the problem, on one line.
    """


class ResultFileError(FormflightError):
    """A result file cannot be read or is not a formflight result."""


class DivergenceError(FormflightError):
    """A simulated drone diverged (NaN, inf or runaway attitude) and the scenario asked to stop."""


class InputFileError(FormflightError):
    """An input file other than a scenario (a planning problem) is missing or invalid."""
