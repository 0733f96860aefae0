"""The ``run-distributed`` command: a run whose drones' logic are agent processes over zenoh."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from formflight.cli.common import out, write_run
from formflight.errors import FormflightError


def run_distributed_command(
    scenario: Annotated[str, typer.Argument(help="Built-in name or scenario file.")],
    agents_per_process: Annotated[
        int, typer.Option(help="Drones whose logic one agent process computes.", min=1)
    ] = 1,
    out_dir: Annotated[
        Path | None, typer.Option("--out", help="Write result.nc and metrics.json here.")
    ] = None,
    seed: Annotated[int | None, typer.Option(help="Override the scenario's seed.", min=0)] = None,
    case: Annotated[str | None, typer.Option(help="One of the file's [cases.NAME].")] = None,
    listen: Annotated[
        str, typer.Option(help="The zenoh endpoint the coordinator listens on.")
    ] = "tcp/127.0.0.1:0",
    hosts_elsewhere: Annotated[
        bool,
        typer.Option(
            help="Start no agent process: print each one's command (to stderr) and wait "
            "for them, started by hand on this or other machines."
        ),
    ] = False,
    realtime: Annotated[
        bool,
        typer.Option(
            help="Pace the physics to the wall clock; each agent ticks on its own "
            "timer (a plan reaches the others one planner period later)."
        ),
    ] = False,
    deadline: Annotated[
        float,
        typer.Option(
            help="Real time: share of a planner period the answers are waited for.",
            min=0.05,
            max=0.95,
        ),
    ] = 0.6,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Fly a scenario with each drone's logic in agent processes over zenoh, in lockstep
    (the same result.nc and metrics as `formflight run`) or in real time
    (docs/distributed.md)."""
    from formflight.distributed.coordinator import LockstepPlanner, host_planner, split_drones
    from formflight.distributed.realtime import RealtimePlanner, realtime_scenario
    from formflight.distributed.zenoh_transport import ZenohTransport
    from formflight.io.scenario import load_scenario
    from formflight.metrics import summarize
    from formflight.simulation import run

    sc = load_scenario(scenario, case)
    if seed is not None:
        sc = sc.replace(seed=seed)
    if out_dir is not None and out_dir.exists() and not out_dir.is_dir():
        raise FormflightError(f"{out_dir}: --out: exists and is not a folder")
    host_planner(sc)  # refuse what the agents cannot run before any process starts
    if realtime:
        sc = realtime_scenario(sc)
    hosts = split_drones(sc.n_drones, agents_per_process)
    timings: dict[str, Any] | None = None
    start = time.perf_counter()
    with ZenohTransport(sc.to_toml(), [d.id for d in sc.drones], hosts, listen,
                        spawn=not hosts_elsewhere, realtime=realtime,
                        announce=_print_host_commands) as transport:  # fmt: skip
        started = time.perf_counter()
        if realtime:
            paced = RealtimePlanner(sc, hosts, transport, deadline)
            result = run(sc, planner=paced)
            flown = time.perf_counter()
            timings = paced.finish().summary()
        else:
            result = run(sc, planner=LockstepPlanner(sc, hosts, transport))
            flown = time.perf_counter()
        sends, resends = transport.sends, transport.resends
        lost = sorted(transport.lost())
    summary: dict[str, Any] = {
        "scenario": sc.name,
        "case": sc.case,
        "controller": result.controller,
        "seed": sc.seed,
        "metrics": summarize(result).to_dict(),
        "agents": {
            "processes": len(hosts),
            "agents_per_process": agents_per_process,
            "phase_messages": sends,
            "resent": resends,
            "hosts_lost": lost,
            "start_s": round(started - start, 3),
            "run_s": round(flown - started, 3),
        },
    }
    if timings is not None:
        summary["agents"]["realtime"] = timings
    if out_dir is not None:
        # The same metrics.json as `formflight run`: the agents' part is printed only.
        plain = {k: v for k, v in summary.items() if k != "agents"}
        write_run(out_dir, result, json.dumps(plain, indent=2) + "\n")
    if as_json:
        sys.stdout.write(json.dumps(summary) + "\n")
        return
    a = summary["agents"]
    if timings is None:
        out.print(
            f"{sc.name}: {a['processes']} agent processes, {a['phase_messages']} phase "
            f"messages ({a['resent']} sent again), started in {a['start_s']:.2f} s, flown in "
            f"{a['run_s']:.2f} s",
            markup=False,
        )
    else:
        lat = timings["latency_ms"]
        out.print(
            f"{sc.name}: {a['processes']} agent processes in real time, started in "
            f"{a['start_s']:.2f} s, flown in {a['run_s']:.2f} s; {timings['messages']} "
            f"messages, latency p50 {lat['p50']} ms, p99 {lat['p99']} ms; deadlines missed "
            f"{sum(timings['deadline_misses'])}, states late {sum(timings['late_states'])}, "
            f"missed {sum(timings['missed_states'])}",
            markup=False,
        )
    if out_dir is not None:
        out.print(f"wrote {out_dir / 'result.nc'} and {out_dir / 'metrics.json'}", markup=False)


def _print_host_commands(commands: list[list[str]]) -> None:
    """``--hosts-elsewhere``: one line per agent process, to run where it will run."""
    import shlex

    sys.stderr.write(f"waiting for {len(commands)} agent processes; start each:\n")
    for c in commands:
        sys.stderr.write(shlex.join(c) + "\n")
    sys.stderr.flush()


def bench_agents_command(
    repeats: Annotated[int, typer.Option(help="Runs of each measurement.", min=1)] = 3,
    realtime: Annotated[
        str | None,
        typer.Option(
            help="Instead: real time, one drone per process, at each of these "
            "process counts (comma-separated, e.g. 10,30), 10 s each."
        ),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Agents over zenoh, timed: lockstep runs (10 drones as 10 processes, 100 drones as
    4) and how fast a killed or hung agent host is noticed; or real-time runs with their
    message latency and deadlines (--realtime); medians of REPEATS."""
    import os
    import signal
    import statistics

    from formflight.io.scenario import load_scenario
    from formflight.studies.agents_bench import detection_times, lockstep_times
    from formflight.studies.bench import formation_scenario

    if realtime is not None:
        from formflight.cli.bench_scale import number_list

        _bench_realtime(number_list("--realtime", realtime), repeats, as_json)
        return

    ten = load_scenario("hierarchical-formation")
    runs = [
        lockstep_times("hierarchical-formation", ten, 1, repeats),
        lockstep_times("generated formation", formation_scenario(100, 10.0, False), 25, repeats),
    ]
    detect = {
        "killed": detection_times(ten, signal.SIGKILL, repeats),
        "hung": detection_times(ten, signal.SIGSTOP, repeats),
    }
    payload = {
        "cores": os.cpu_count(),
        "load_average": list(os.getloadavg()),
        "lockstep": [
            {"scenario": r.name, "drones": r.drones, "processes": r.processes,
             "simulated_s": r.simulated_s, "start_s": r.start_s, "flight_s": r.flight_s,
             "median_total_s": r.total_s, "real_time_factor": r.real_time_factor}
            for r in runs
        ],
        "detection_s": {k: v for k, v in detect.items()},
        "detection_median_s": {k: statistics.median(v) for k, v in detect.items()},
    }  # fmt: skip
    if as_json:
        sys.stdout.write(json.dumps(payload) + "\n")
        return
    for r in runs:
        out.print(
            f"{r.name}: {r.drones} drones as {r.processes} processes, {r.simulated_s:g} s "
            f"simulated: start {statistics.median(r.start_s):.2f} s, flight "
            f"{statistics.median(r.flight_s):.2f} s (x{r.real_time_factor:.2f} real time), "
            f"total {r.total_s:.2f} s; medians of {repeats}",
            markup=False,
        )
    for kind, values in detect.items():
        out.print(
            f"a {kind} agent host noticed after {statistics.median(values) * 1e3:.1f} ms "
            f"(median of {repeats})",
            markup=False,
        )


def _bench_realtime(counts: list[int], repeats: int, as_json: bool) -> None:
    """``bench-agents --realtime``: a generated formation of N drones as N processes."""
    import os
    import statistics

    from formflight.studies.agents_bench import realtime_runs
    from formflight.studies.bench import formation_scenario

    rows: list[dict[str, Any]] = []
    for n in counts:
        runs = realtime_runs(formation_scenario(n, 10.0, False), 1, repeats)

        def median(path: tuple[str, ...], runs: list[dict[str, Any]] = runs) -> float:
            values = []
            for r in runs:
                v: Any = r
                for key in path:
                    v = v[key]
                values.append(sum(v) if isinstance(v, list) else v)
            return float(statistics.median(values))

        rows.append({
            "processes": n,
            "latency_p50_ms": median(("latency_ms", "p50")),
            "latency_p99_ms": median(("latency_ms", "p99")),
            "deadline_misses": median(("deadline_misses",)),
            "late_states": median(("late_states",)),
            "missed_states": median(("missed_states",)),
            "compute_p99_ms": median(("compute_ms", "p99")),
            "coordinator_lag_p99_ms": median(("coordinator_lag_ms", "p99")),
            "equal_to_oracle": [r["equal_to_oracle"] for r in runs],
            "runs": runs,
        })  # fmt: skip
    payload = {"cores": os.cpu_count(), "load_average": list(os.getloadavg()), "realtime": rows}
    if as_json:
        sys.stdout.write(json.dumps(payload) + "\n")
        return
    for r in rows:
        out.print(
            f"real time, {r['processes']} processes, 10 s: latency p50 "
            f"{r['latency_p50_ms']:.2f} ms, p99 {r['latency_p99_ms']:.2f} ms; deadlines missed "
            f"{r['deadline_misses']:g}, states late {r['late_states']:g}, missed "
            f"{r['missed_states']:g}; tick compute p99 {r['compute_p99_ms']:.2f} ms; equal to "
            f"the in-process run: {sum(r['equal_to_oracle'])} of {len(r['equal_to_oracle'])}; "
            f"medians of {repeats}",
            markup=False,
        )
