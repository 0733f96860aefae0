"""The project's own exceptions; the CLI turns each into one line and exit status 2.

Every error caused by input carries, where there is one, the file (``source``)
and the key path in it (``key``), and reads as one line ``SOURCE: KEY: problem``.
"""

from __future__ import annotations


class FormflightError(Exception):
    """Base class of every error formflight raises on purpose.

    Parameters
    ----------
    message : str
        The problem, one line. Callers that already wrote ``SOURCE: KEY: ...``
        into it may leave ``source`` and ``key`` out.
    source : str, optional
        The file (or ``<python>`` for a scenario built in code) the input came from.
    key : str, optional
        The dotted key path in it, ``drones.list[3].pad``.
    """

    def __init__(self, message: str, *, source: str | None = None, key: str | None = None):
        self.message = message
        self.source = source
        self.key = key
        super().__init__(": ".join(p for p in (source, key, message) if p))

    def __reduce__(self) -> tuple[object, ...]:
        # Keyword-only arguments do not survive the default pickling, and
        # errors cross process pools.
        return (_rebuild, (type(self), self.message, self.source, self.key))


def _rebuild(
    cls: type[FormflightError], message: str, source: str | None, key: str | None
) -> FormflightError:
    return cls(message, source=source, key=key)


class ScenarioError(FormflightError, ValueError):
    """A scenario file is missing, malformed or invalid.

    The message names the file, the key path and the problem, on one line.
    """


class ResultFileError(FormflightError):
    """A result file cannot be read or is not a formflight result."""


class DivergenceError(FormflightError):
    """A simulated drone diverged (NaN, inf or runaway attitude) and the scenario asked to stop."""


class InputFileError(FormflightError, ValueError):
    """An input file other than a scenario (a planning problem) is missing or invalid."""


class InvalidArgumentError(FormflightError, ValueError):
    """A library function was given a value it cannot use (a shape, a range, a name)."""


class ControllerDesignError(FormflightError, ValueError):
    """A controller cannot be designed from its settings, or its design would not be stable.

    The message names the setting at fault (``r[0]``, ``lead_pole``) and why,
    on one line; ``io.controller`` adds the file and the table
    (``FILE: controller.lqr: ...``).
    """


class AssignmentError(FormflightError, ValueError):
    """Invalid input to an assignment or TPS function (``planning.assignment``, ``.tps``)."""
