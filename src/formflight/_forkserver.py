"""Multiprocessing's fork server, started warm: the parent of the processes we fork."""

from __future__ import annotations

import signal


def start_forkserver(preload: list[str]) -> bool:
    """Start multiprocessing's fork server, the parent of the local cluster's workers
    (and of the agent hosts, ``distributed.zenoh_transport``); whether there is one.

    Ctrl-C reaches the whole process group, workers included. The server starts
    with SIGINT ignored, and every process it forks starts so too, so the workers
    never see it: the command ends them itself, closing the cluster (its nannies
    end the workers with SIGTERM), and an interrupted study prints one line, not a
    traceback from every worker. SIGINT is ignored here only for the instant of
    the server's start. The server imports ``preload`` once (the first caller's
    list, if it is already running), so a worker starts by a fork, not by
    importing numpy, numba and the simulator.
    """
    import multiprocessing as mp
    from multiprocessing import forkserver

    if "forkserver" not in mp.get_all_start_methods():
        return False
    mp.get_context("forkserver").set_forkserver_preload(preload)
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        forkserver.ensure_running()
    finally:
        signal.signal(signal.SIGINT, before)
    return True
