"""The one runner of the studies: independent runs on dask.distributed.

Every study (the sweep and the tuner, the controller comparison, the landing
and link sweeps, the reconfiguration benchmarks) hands its runs to a dask
cluster: by default a LocalCluster of single-threaded worker processes on
loopback, sized to the machine; or an existing scheduler given by address,
which is how a study leaves one machine. :func:`dask_client` makes either;
:func:`map_runs` is ``[fn(*job) for job in jobs]`` on it, in order, several
runs to a task.

The runs are the same on every engine (the same function on the same
arguments; nothing in a run depends on the process it runs in), so a study
gives the same numbers on one process, a local cluster or a remote one;
only measured wall times differ.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import uuid
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import CancelledError
from typing import Any, TypeVar

from formflight._forkserver import start_forkserver
from formflight.errors import FormflightError

T = TypeVar("T")

# How long the client waits for a scheduler given by address [s].
CONNECT_TIMEOUT_S = 20
# Any free port on loopback.
LOOPBACK = "127.0.0.1:0"
# The most runs in one task: little is lost with a killed worker.
MAX_BATCH = 20


class StudyStopped(FormflightError):
    """A study's cluster went away, or a run killed every worker that took it."""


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
    import dask

    n = workers or os.cpu_count() or 1
    # Workers fork from one server process (see start_forkserver), not spawned afresh.
    with (
        dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"}),
        contextlib.ExitStack() as stack,
    ):
        start_forkserver(FORKSERVER_PRELOAD)
        cluster = stack.enter_context(LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
            scheduler_port=0, dashboard_address=None, silence_logs=logging.CRITICAL,
            # Scheduler and workers serve HTTP (health, metrics) even without a
            # dashboard, by default on every interface (the scheduler on 8787).
            scheduler_kwargs={"dashboard_address": LOOPBACK},
            worker_dashboard_address=LOOPBACK,
        ))  # fmt: skip
        yield stack.enter_context(Client(cluster))


# What the fork server imports once, so that each worker forked from it starts warm.
FORKSERVER_PRELOAD = ["distributed", "formflight.simulation.run", "formflight.metrics"]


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


def batches(items: Sequence[T], size: int) -> Iterator[list[T]]:
    """``items`` in consecutive batches of ``size`` (the last may be shorter)."""
    for k in range(0, len(items), size):
        yield list(items[k : k + size])


def default_batch(n_runs: int, n_workers: int) -> int:
    """Runs per task: about four tasks per worker, so a slow task does not hold the end
    of the study, and at most ``MAX_BATCH`` runs, so little is lost with a killed worker."""
    return max(1, min(MAX_BATCH, math.ceil(n_runs / max(4 * n_workers, 1))))


def run_jobs(fn: Callable[..., T], jobs: list[tuple]) -> list[T]:
    """``[fn(*job) for job in jobs]``: one task's work on a worker."""
    return [fn(*job) for job in jobs]


def map_runs(
    fn: Callable[..., T],
    jobs: Sequence[tuple],
    processes: int | None = None,
    scheduler: str | None = None,
    batch: int | None = None,
) -> list[T]:
    """``[fn(*job) for job in jobs]``, in order, on a dask cluster.

    Parameters
    ----------
    fn : callable
        A module-level function (workers import it by name).
    jobs : sequence of tuple
        Its arguments, one tuple per run.
    processes : int, optional
        Worker processes of the local cluster; default one per core, up to the number of
        runs. 1 (and no ``scheduler``) runs everything in this process.
    scheduler : str, optional
        Address of a running dask scheduler (``tcp://HOST:PORT``) to run on instead.
    batch : int, optional
        Runs per task; default :func:`default_batch`.

    Raises
    ------
    Exception
        The first error a run raised, as it was raised (the others are cancelled).
    StudyStopped
        The scheduler went away, or a run killed every worker that took it.
    """
    jobs = list(jobs)
    workers = min(len(jobs), processes or os.cpu_count() or 1)
    if scheduler is None and workers <= 1:
        return run_jobs(fn, jobs)
    from distributed import KilledWorker, as_completed

    with dask_client(scheduler, workers if scheduler is None else None) as client:
        n = max(len(client.scheduler_info().get("workers", {})), 1)
        size = batch or default_batch(len(jobs), n)
        parts = list(batches(jobs, size))
        futures = {
            client.submit(run_jobs, fn, part, key=f"formflight-{uuid.uuid4().hex}"): k
            for k, part in enumerate(parts)
        }
        done: dict[int, list[T]] = {}
        failed = None
        try:
            for future in as_completed(list(futures)):
                if future.status == "error":
                    failed = future
                    break
                done[futures[future]] = future.result()
        except (CancelledError, OSError) as exc:
            raise StudyStopped(f"lost the scheduler ({type(exc).__name__})") from None
        finally:
            for future in futures:
                if future is not failed:
                    future.cancel()
        if failed is not None:
            if isinstance(failed.exception(), KilledWorker):
                raise StudyStopped("a run killed every worker that took it (dask's KilledWorker)")
            failed.result()  # the run's own error, as it was raised
    return [result for k in range(len(parts)) for result in done[k]]
