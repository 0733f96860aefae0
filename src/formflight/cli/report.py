"""The ``report`` command: run the thesis suite into an offline HTML report."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer


def report_command(
    out_dir: Annotated[Path, typer.Option("--out", help="Report folder; index.html goes here.")],
    quick: Annotated[
        bool, typer.Option(help="The short suite: fewer cases, smaller swarms, fewer frames.")
    ] = False,
    studies: Annotated[
        Path | None,
        typer.Option(help="A finished make claim-study folder: adds the studies section."),
    ] = None,
) -> None:
    """Run the thesis suite and write DIR/index.html with its tables, plots and animations."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from formflight.errors import FormflightError
    from formflight.report import build_report

    if out_dir.exists() and not out_dir.is_dir():
        raise FormflightError(f"{out_dir}: --out: exists and is not a folder")
    if studies is not None and not studies.is_dir():
        raise FormflightError(f"{studies}: --studies: not a folder")
    console = Console(stderr=True)
    # A live bar on a terminal; elsewhere (a log) only the finished bar, so a failed
    # or interrupted build leaves nothing but its one line.
    live = console.is_terminal
    with Progress(
        TextColumn("report"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.description}"),
        TimeElapsedColumn(),
        console=console,
        disable=not live,
    ) as bar:
        task = bar.add_task("starting", total=None)

        def progress(label: str, done: int, total: int) -> None:
            bar.update(task, description=label, completed=done, total=total)

        try:
            path = build_report(out_dir, quick=quick, progress=progress, studies_dir=studies)
        except BaseException:
            bar.live.transient = True  # the terminal's bar goes too
            raise
    if not live:
        console.print(bar.get_renderable())
    sys.stdout.write(f"{path}\n")
