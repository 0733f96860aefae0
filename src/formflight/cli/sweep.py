"""``formflight sweep``: the body of the command (parsing, the cluster, printing)."""

from __future__ import annotations

import contextlib
import json
import logging
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from formflight.errors import FormflightError
from formflight.studies import sweep as sw

# How long the client waits for a scheduler given by address [s].
CONNECT_TIMEOUT_S = 20


def _names(option: str, text: str) -> tuple[str, ...]:
    names = tuple(dict.fromkeys(w.strip() for w in text.split(",") if w.strip()))
    if not names:
        raise FormflightError(f"{option}: give one or more names, got {text!r}")
    return names


@contextlib.contextmanager
def dask_client(scheduler: str | None, workers: int | None) -> Iterator[Any]:
    """A client of the scheduler at ``scheduler``, or of a LocalCluster on loopback.

    The LocalCluster has ``workers`` single-threaded worker processes (default one per
    core), no dashboard, and ends with the block whatever happens in it.
    """
    from distributed import Client, LocalCluster

    # dask's own loggers print tracebacks of what the command reports in one line.
    for name in list(logging.Logger.manager.loggerDict):
        if name.split(".")[0] in ("distributed", "tornado", "asyncio", "bokeh"):
            logging.getLogger(name).setLevel(logging.CRITICAL)
    if scheduler is not None:
        _reachable(scheduler)
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:
            raise FormflightError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        with client:
            yield client
        return
    n = workers or os.cpu_count() or 1
    with (
        LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
            scheduler_port=0, dashboard_address=None, silence_logs=logging.CRITICAL,
        ) as cluster,
        Client(cluster) as client,
    ):  # fmt: skip
        yield client


def _reachable(address: str) -> None:
    """Refuse at once a ``tcp://HOST:PORT`` nothing listens on (the client would wait)."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    try:
        port = parts.port
    except ValueError:
        raise FormflightError(f"--scheduler {address}: not tcp://HOST:PORT") from None
    if parts.scheme != "tcp" or parts.hostname is None or port is None:
        return  # another transport: the client says what is wrong
    try:
        socket.create_connection((parts.hostname, port), timeout=5.0).close()
    except OSError as exc:
        raise FormflightError(f"--scheduler {address}: cannot connect ({exc})") from None


def sweep(
    out: Console,
    scenario: str,
    settings: list[str],
    cases: str,
    controllers: str,
    seeds: str,
    out_dir: Path,
    scheduler: str | None,
    workers: int | None,
    batch: int | None,
    save_results: bool,
    as_json: bool,
) -> None:
    """Check the sweep, run what is missing from its table, print what it kept."""
    if out_dir.exists() and not out_dir.is_dir():
        raise FormflightError(f"{out_dir}: --out: exists and is not a folder")
    plan = sw.plan_sweep(
        scenario,
        [sw.parse_setting(s) for s in settings],
        _names("--cases", cases),
        _names("--controllers", controllers),
        sw.parse_seeds(seeds),
    )
    console = Console(stderr=True)
    live = console.is_terminal
    with Progress(
        TextColumn("sweep"), BarColumn(), MofNCompleteColumn(),
        TextColumn("{task.description}"), TimeElapsedColumn(),
        console=console, disable=not live,
    ) as bar:  # fmt: skip
        task = bar.add_task("starting", total=None)

        def show(p: sw.SweepProgress) -> None:
            bar.update(
                task,
                total=p.total,
                completed=p.kept_before + p.done + p.failed,
                description=f"done {p.done}, failed {p.failed}, remaining {p.remaining}"
                + (f", kept from before {p.kept_before}" if p.kept_before else ""),
            )

        try:
            with dask_client(scheduler, workers) as client:
                progress = sw.run_sweep(plan, out_dir, client, batch, save_results, show)
        except BaseException:
            bar.live.transient = True
            raise
    summary = {
        "runs": progress.total,
        "kept_from_before": progress.kept_before,
        "done": progress.done,
        "failed": progress.failed,
        "table": str(out_dir / sw.TABLE),
    }
    if as_json:
        sys.stdout.write(json.dumps(summary) + "\n")
        return
    out.print(
        f"{progress.total} runs: {progress.done} done now, {progress.failed} failed, "
        f"{progress.kept_before} kept from before; table {out_dir / sw.TABLE}",
        markup=False,
    )
