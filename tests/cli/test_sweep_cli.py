"""`formflight sweep` as a user runs it: against a scheduler and two workers started by
hand on loopback, with one worker killed mid-sweep; stopped by Ctrl-C and run again.

Every process (scheduler, workers, the command and its local cluster) runs in its own
process group, and the whole group is ended on every path (``tests.processes``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from formflight.studies import sweep as sw
from tests.cli.test_cli import _bad, ff
from tests.processes import end_group, signal_group

DASK = [sys.executable, "-m", "distributed.cli"]
# The runs: the one-drone step response, its noise drawn from the seed.
ARGS = ["step-response", "--set", "sensor_noise.position=0.01"]
WAIT_S = 120.0  # the most any wait below may take [s]


def _start(cmd: list[str], log: Path) -> subprocess.Popen[str]:
    with log.open("w") as f:
        return subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, text=True,
                                start_new_session=True)  # fmt: skip


def _until(what: str, ready: callable, procs: list[subprocess.Popen[str]]) -> None:
    deadline = time.monotonic() + WAIT_S
    while not ready():
        if time.monotonic() > deadline or any(p.poll() not in (None, 0) for p in procs):
            raise AssertionError(f"gave up waiting for {what}")
        time.sleep(0.1)


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[tuple[str, list[subprocess.Popen[str]]]]:
    """A scheduler and two single-threaded workers (no nanny), each its own process."""
    file = tmp_path / "scheduler.json"
    dask = Path(sys.executable).with_name("dask")
    procs = [_start([str(dask), "scheduler", "--host", "127.0.0.1", "--port", "0",
                     "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
                     "--scheduler-file", str(file)],
                    tmp_path / "scheduler.log")]  # fmt: skip
    try:
        _until("the scheduler", lambda: file.is_file() and file.stat().st_size > 0, procs)
        address = json.loads(file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for k in range(2):
            procs.append(_start(
                [str(dask), "worker", address, "--nthreads", "1", "--no-nanny",
                 "--no-dashboard", "--dashboard-address", "127.0.0.1:0", "--host",
                 "127.0.0.1", "--death-timeout", "60"],
                tmp_path / f"worker{k}.log",
            ))  # fmt: skip
        yield address, procs
    finally:
        for p in reversed(procs):
            end_group(p)


def _parts(out: Path) -> int:
    return len(list((out / sw.PARTS).glob("part-*.parquet"))) if (out / sw.PARTS).is_dir() else 0


def test_a_worker_killed_mid_sweep_loses_no_run_and_repeats_none(
    cluster: tuple[str, list[subprocess.Popen[str]]], tmp_path: Path
) -> None:
    address, procs = cluster
    out = tmp_path / "out"
    n = 16
    cmd = [sys.executable, "-m", "formflight", "sweep", *ARGS, "--seeds", f"0-{n - 1}",
           "--batch", "1", "--scheduler", address, "--out", str(out), "--json"]  # fmt: skip
    sweep = _start(cmd, tmp_path / "sweep.log")
    try:
        _until("the first finished runs", lambda: _parts(out) >= 2, [sweep])
        os.killpg(procs[1].pid, signal.SIGKILL)  # a worker, mid-sweep
        sweep.wait(timeout=WAIT_S)
    finally:
        end_group(sweep)
    log = (tmp_path / "sweep.log").read_text()
    assert sweep.returncode == 0, log
    assert procs[1].poll() is not None and procs[2].poll() is None  # one left, working
    rows = pq.read_table(out / sw.TABLE).to_pylist()
    ids = [r["run_id"] for r in rows]
    planned = sw.plan_sweep(ARGS[0], [sw.parse_setting(ARGS[2])], seeds=range(n)).runs()
    assert sorted(ids) == sorted(r.run_id for r in planned)  # every run, each once
    assert all(r["error"] is None for r in rows)
    assert json.loads(log.strip().splitlines()[-1])["done"] == n


def test_the_scheduler_gone_keeps_the_finished_runs_in_one_line(
    cluster: tuple[str, list[subprocess.Popen[str]]], tmp_path: Path
) -> None:
    address, procs = cluster
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "formflight", "sweep", *ARGS, "--seeds", "0-999",
           "--batch", "1", "--scheduler", address, "--out", str(out)]  # fmt: skip
    sweep = _start(cmd, tmp_path / "sweep.log")
    try:
        _until("the first finished runs", lambda: _parts(out) >= 2, [sweep])
        os.killpg(procs[0].pid, signal.SIGKILL)  # the scheduler
        sweep.wait(timeout=WAIT_S)
    finally:
        end_group(sweep)
    lines = (tmp_path / "sweep.log").read_text().strip().splitlines()
    assert sweep.returncode == 2 and len(lines) == 1, lines
    assert "lost the scheduler" in lines[0] and "Traceback" not in lines[0]
    kept = len(pq.read_table(out / sw.TABLE))
    assert f"{kept} of 1000 runs kept" in lines[0] and kept >= 2


def test_ctrl_c_keeps_the_finished_runs_and_the_same_command_does_the_rest(
    tmp_path: Path,
) -> None:
    out = tmp_path / "out"
    n = 12
    cmd = [sys.executable, "-m", "formflight", "sweep", *ARGS, "--seeds", f"0-{n - 1}",
           "--batch", "1", "--workers", "1", "--out", str(out), "--json"]  # fmt: skip
    first = _start(cmd, tmp_path / "first.log")
    try:
        _until("the first finished runs", lambda: _parts(out) >= 2, [first])
        signal_group(first, signal.SIGINT)  # Ctrl-C reaches the whole group
        first.wait(timeout=WAIT_S)
    finally:
        end_group(first)
    assert first.returncode == 130, (tmp_path / "first.log").read_text()
    kept = len(pq.read_table(out / sw.TABLE))
    assert 2 <= kept < n
    res = ff("sweep", *ARGS, "--seeds", f"0-{n - 1}", "--workers", "1", "--out", str(out),
             "--json")  # fmt: skip
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert (summary["kept_from_before"], summary["done"]) == (kept, n - kept)
    ids = [r["run_id"] for r in pq.read_table(out / sw.TABLE).to_pylist()]
    assert len(ids) == len(set(ids)) == n


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--set", "formation.max_sped=1"], ["max_sped"]),
        (["--set", "nokey"], ["--set", "nokey"]),
        (["--seeds", "9-1"], ["--seeds"]),
        (["--controllers", "magic"], ["--controllers", "magic"]),
        (["--scheduler", "tcp://127.0.0.1:9"], ["--scheduler"]),
    ],
)
def test_bad_input_is_one_line_and_exit_2_before_anything_runs(
    tmp_path: Path, args: list[str], words: list[str]
) -> None:
    out = tmp_path / "out"
    _bad(ff("sweep", "step-response", "--out", str(out), *args), *words)
    assert not (out / sw.TABLE).exists()
