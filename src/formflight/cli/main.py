"""The ``formflight`` entry point: how a command ends (exit status, its one line on stderr).

The commands live in ``formflight.cli.app``. This module stays light: ``main``
makes Ctrl-C and SIGTERM raise before the commands, typer and numba load, so an
interruption at start-up ends like one anywhere else. ``app`` and ``fmt`` are
still found here, loaded on first use.
"""

from __future__ import annotations

import sys
from typing import Any

from formflight.cli import interrupt

INTERRUPTED = "formflight: interrupted"


def main() -> None:
    """Run the command line; exit 0, 2 on a formflight error, 130/143 on SIGINT/SIGTERM."""
    watch = interrupt.install()
    try:
        from formflight.cli.app import app

        code = app(standalone_mode=False)
    except BaseException as exc:  # every way out ends in one status
        watch.release()
        status = _exit_status(exc, watch)
    else:
        watch.release()
        # Without standalone mode click returns an Exit's status (``--help``: 0), not raises it.
        status = code if isinstance(code, int) else 0
        if watch.exit_code is not None:  # its Interrupted was swallowed on the way
            _say(INTERRUPTED)
            status = watch.exit_code
    sys.exit(status)


def _exit_status(exc: BaseException, watch: interrupt.Watch) -> int:
    """Print what ``exc`` means in one line on stderr and return the exit status; or re-raise."""
    stopped = watch.exit_code
    if stopped is None and (cause := interrupt.interruption(exc)) is not None:
        stopped = cause.exit_code  # a KeyboardInterrupt of a library's own
    if stopped is not None:  # also when clean-up failed on the way out of an interruption
        _say(INTERRUPTED)
        return stopped
    if isinstance(exc, SystemExit):
        raise exc
    from formflight.errors import FormflightError

    if isinstance(exc, FormflightError):
        _say(f"formflight: error: {exc}")
        return 2
    import typer

    if isinstance(exc, typer.Abort):
        return 130
    if isinstance(exc, typer.Exit):
        return int(exc.exit_code)
    if isinstance(exc, _click_exceptions()):  # usage errors and the like
        exc.show()  # type: ignore[attr-defined]  # a ClickException of either copy
        return int(exc.exit_code)  # type: ignore[attr-defined]
    raise exc


def _say(line: str) -> None:
    # Plain write: the line must come out even if the console objects never loaded.
    try:
        sys.stdout.flush()
    except (OSError, ValueError):  # a closed or broken stdout must not hide the line
        pass
    sys.stderr.write(line + "\n")
    sys.stderr.flush()


def __getattr__(name: str) -> Any:
    # ``from formflight.cli.main import app`` (tests, typer.testing) keeps working.
    if name in ("app", "fmt", "out", "err"):
        from formflight.cli import app as commands

        return getattr(commands, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _click_exceptions() -> tuple[type[Exception], ...]:
    """The ClickException classes typer may raise: its own copy of click (typer >= 0.20),
    and click itself, which other packages (dask) install beside it."""
    found: list[type[Exception]] = []
    try:
        from typer._click.exceptions import ClickException as Vendored

        found.append(Vendored)
    except ImportError:
        pass
    try:
        from click import ClickException

        found.append(ClickException)
    except ImportError:
        pass
    return tuple(found)
