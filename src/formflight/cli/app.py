"""The ``formflight`` commands: parsing and printing only (``cli.main`` runs them)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape
from rich.table import Table

from formflight.cli.common import (
    EXPORT_PANEL,
    PICTURE_PANEL,
    RUN_PANEL,
    STUDY_PANEL,
    Processes,
    Scheduler,
    err,
    fmt,
    out,
    write_run,
)
from formflight.errors import FormflightError

app = typer.Typer(
    help="Distributed formation control of UAV swarms.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.command(rich_help_panel=RUN_PANEL)
def scenarios() -> None:
    """List the built-in scenarios, one line each."""
    from formflight.io.scenario import builtin_names, load_scenario

    for name in builtin_names():
        sys.stdout.write(f"{name:26s} {load_scenario(name).description}\n")


@app.command(rich_help_panel=RUN_PANEL)
def show(name: str) -> None:
    """Print a built-in scenario's TOML, to copy and edit."""
    from formflight.io.scenario import builtin_text

    sys.stdout.write(builtin_text(name))


@app.command(rich_help_panel=RUN_PANEL)
def validate(file: str) -> None:
    """Check a scenario file (or built-in name) and say what it holds."""
    from formflight.io.scenario import load_scenario

    sc = load_scenario(file)
    out.print(
        f"{file}: ok: {sc.name!r}, {sc.n_drones} drone(s), {sc.duration:g} s, "
        f"plant {sc.simulation.plant}, controller {sc.controller.type}, "
        f"cases {', '.join(sc.cases)}",
        markup=False,
        highlight=False,
        soft_wrap=True,  # one line, however long the path
    )


@app.command("run", rich_help_panel=RUN_PANEL)
def run_command(
    scenario: Annotated[str, typer.Argument(help="Built-in name or scenario file.")],
    controller: Annotated[
        str | None,
        typer.Option(help="Override the controller: lqr, smc, pid or a registered law's name."),
    ] = None,
    out_dir: Annotated[
        Path | None, typer.Option("--out", help="Write result.nc and metrics.json here.")
    ] = None,
    seed: Annotated[int | None, typer.Option(help="Override the scenario's seed.", min=0)] = None,
    case: Annotated[str | None, typer.Option(help="One of the file's [cases.NAME].")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    stream: Annotated[
        bool | None,
        typer.Option(
            "--stream/--no-stream",
            help="Write the logs to --out's result.nc as the run flies, in bounded memory "
            "(default: when they would take over 1 GB).",
        ),
    ] = None,
) -> None:
    """Simulate a scenario and print its metrics."""
    from formflight.io.checks import run_size
    from formflight.io.scenario import load_scenario
    from formflight.metrics import summarize
    from formflight.simulation import run

    sc = load_scenario(scenario, case)
    if seed is not None:
        sc = sc.replace(seed=seed)
    if out_dir is not None and out_dir.exists() and not out_dir.is_dir():
        raise FormflightError(f"{out_dir}: --out: exists and is not a folder")
    if stream and out_dir is None:
        raise FormflightError("--stream: needs --out, the folder the logs stream to")
    if stream is None:
        stream = out_dir is not None and run_size(sc)[1] > STREAM_ABOVE_BYTES

    def summary_of(result: Any, metrics: dict[str, Any]) -> dict[str, Any]:
        return {
            "scenario": sc.name,
            "case": sc.case,
            "controller": result.controller,
            "seed": sc.seed,
            "metrics": metrics,
        }

    if stream:
        assert out_dir is not None
        summary = _streamed_run(sc, controller, out_dir, summary_of)
    else:
        result = _with_progress(sc, controller, run)
        summary = summary_of(result, summarize(result).to_dict())
        if out_dir is not None:
            write_run(out_dir, result, json.dumps(summary, indent=2) + "\n")
    if as_json:
        sys.stdout.write(json.dumps(summary) + "\n")
        return
    _print_metrics(summary)
    if out_dir is not None:
        out.print(f"wrote {out_dir / 'result.nc'} and {out_dir / 'metrics.json'}", markup=False)


@app.command("compare", rich_help_panel=STUDY_PANEL)
def compare_command(
    scenario: Annotated[str, typer.Argument(help="Built-in name or scenario file.")],
    controllers: Annotated[str, typer.Option(help="Comma-separated controllers.")] = "lqr,smc",
    cases: Annotated[str, typer.Option(help="Comma-separated cases.")] = "nominal",
    processes: Processes = None,
    scheduler: Scheduler = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Compare controllers over a scenario's cases: settling, overshoot, separation, effort."""
    from formflight.studies.compare import THESIS_SMC_OVER_LQR, compare, settling_ratios

    ctrl = [c.strip() for c in controllers.split(",") if c.strip()]
    case_list = [c.strip() for c in cases.split(",") if c.strip()]
    if not ctrl or not case_list:
        raise FormflightError("--controllers and --cases: give at least one name each")
    runs = compare(scenario, ctrl, case_list, processes, scheduler)
    ratios = settling_ratios(runs) if {"lqr", "smc"} <= set(ctrl) else {}
    if as_json:
        payload = {
            "scenario": scenario,
            "results": [
                {"case": r.case, "controller": r.controller, "metrics": r.metrics} for r in runs
            ],
            "smc_over_lqr_settling": ratios,
            "thesis_smc_over_lqr_settling": THESIS_SMC_OVER_LQR,
        }
        sys.stdout.write(json.dumps(payload) + "\n")
        return
    table = Table(title=f"{scenario}: controller comparison")
    cols = {
        "case": None,
        "controller": None,
        "swarm settle [s]": "settling_time_s",
        "mean settle [s]": "mean_settling_time_s",
        "max over [%]": "max_overshoot_pct",
        "rms err [m]": "rms_error_m",
        "min sep [m]": "min_separation_m",
        "collisions": "collisions",
        "effort [J]": "rotor_energy_j",
    }
    for title, key in cols.items():  # names are never cut: rich squeezes the numbers instead
        table.add_column(escape(title), justify="right", no_wrap=key is None)
    for r in runs:
        swarm = r.metrics["swarm"]
        table.add_row(r.case, r.controller, *(fmt(swarm[k]) for k in list(cols.values())[2:]))
    out.print(table)
    for case, ratio in ratios.items():
        out.print(
            f"{case}: SMC/LQR swarm settling ratio {fmt(ratio)} "
            f"(thesis, nominal: {THESIS_SMC_OVER_LQR})",
            markup=False,
        )


@app.command("reconfigure", rich_help_panel=RUN_PANEL)
def reconfigure_command(
    problem: Annotated[Path, typer.Argument(help="Problem file: positions, slots, failed.")],
    method: Annotated[str, typer.Option(help="distance, time, capt or tps.")] = "distance",
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Assign the surviving drones to the new formation's slots and report the moves."""
    import time

    import numpy as np

    from formflight.dynamics.params import QuadParams
    from formflight.errors import AssignmentError
    from formflight.io.problem import load_problem
    from formflight.planning.assignment import METHODS, assign, capt_separation_ok
    from formflight.planning.transitions import synchronized_min_separation

    if method not in METHODS:
        raise FormflightError(f"--method: {method!r} is not one of {', '.join(METHODS)}")
    prob = load_problem(problem)
    alive = prob.survivors
    start = prob.positions[alive]
    t0 = time.perf_counter()
    try:
        slot = assign(start, prob.slots, method)  # type: ignore[arg-type]  # checked above
    except AssignmentError as exc:  # the problem's values, so the problem's file
        raise AssignmentError(exc.message, source=str(problem), key=exc.key) from None
    compute = time.perf_counter() - t0
    goal = prob.slots[slot]
    moves = np.linalg.norm(goal - start, axis=1)
    separation = synchronized_min_separation(start, goal)
    summary: dict[str, Any] = {
        "method": method,
        "assignment": [
            {"drone": int(i), "slot": int(j), "target": goal[k].tolist()}
            for k, (i, j) in enumerate(zip(alive, slot, strict=True))
        ],
        "total_distance_m": float(moves.sum()),
        "max_distance_m": float(moves.max()),
        "min_separation_m": None if np.isinf(separation) else separation,
        "capt_condition_holds": capt_separation_ok(
            start, prob.slots, slot, QuadParams().drone_radius
        ),
        "compute_time_s": compute,
    }
    if as_json:
        sys.stdout.write(json.dumps(summary) + "\n")
        return
    table = Table(title=f"{problem}: {method} assignment")
    for col in ("drone", "slot", "target [m]", "move [m]"):
        table.add_column(escape(col), justify="right")
    for k, row in enumerate(summary["assignment"][:30]):
        target = ", ".join(f"{v:.2f}" for v in row["target"])
        table.add_row(str(row["drone"]), str(row["slot"]), target, f"{moves[k]:.3f}")
    out.print(table)
    for key in ("total_distance_m", "max_distance_m", "min_separation_m", "compute_time_s"):
        out.print(f"{key}: {fmt(summary[key])}", markup=False)
    out.print(f"capt_condition_holds: {summary['capt_condition_holds']}", markup=False)


@app.command("reconfigure-benchmark", rich_help_panel=STUDY_PANEL)
def reconfigure_benchmark_command(
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    quick: Annotated[bool, typer.Option(help="Two small swarms instead of six.")] = False,
    seed: Annotated[int, typer.Option(help="Seeds the failure sets.", min=0)] = 0,
    processes: Processes = None,
    scheduler: Scheduler = None,
) -> None:
    """Six swarms x two failure sets x four methods, flown; TPS lambda study; findings."""
    from formflight.cli.reconfigure_bench import reconfigure_benchmark

    reconfigure_benchmark(out, as_json, quick, seed, processes, scheduler)


@app.command("sweep", rich_help_panel=STUDY_PANEL)
def sweep_command(
    scenario: Annotated[str, typer.Argument(help="Built-in name or scenario file.")],
    out_dir: Annotated[Path, typer.Option("--out", help="Folder of the table (runs.parquet).")],
    settings: Annotated[
        list[str] | None,
        typer.Option("--set", help="KEY=V1,V2,...: a dotted key of the scenario and its values."),
    ] = None,
    cases: Annotated[str, typer.Option(help="Cases, comma-separated.")] = "nominal",
    controllers: Annotated[str, typer.Option(help="Controllers, comma-separated.")] = "lqr",
    seeds: Annotated[str, typer.Option(help="Seeds: 0-199, or 0,3,5-7.")] = "0",
    scheduler: Scheduler = None,
    workers: Annotated[
        int | None, typer.Option(help="Worker processes of the local cluster.", min=1)
    ] = None,
    batch: Annotated[int | None, typer.Option(help="Runs per task.", min=1)] = None,
    save_results: Annotated[
        bool, typer.Option("--save-results", help="Keep each run's result.nc too.")
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """A grid of runs on dask: settings x cases x controllers x seeds, one Parquet table;
    run again, it does only the runs missing from the table."""
    from formflight.cli.sweep import sweep

    sweep(out, scenario, settings or [], cases, controllers, seeds, out_dir, scheduler,
          workers, batch, save_results, as_json)  # fmt: skip


@app.command("sweep-summary", rich_help_panel=STUDY_PANEL)
def sweep_summary_command(
    folder: Annotated[Path, typer.Argument(help="A sweep's --out folder.")],
    numerator: Annotated[str, typer.Option(help="Controller on top of the ratio.")] = "smc",
    denominator: Annotated[str, typer.Option(help="Controller below.")] = "lqr",
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Per case of a sweep: one controller's mean settling time over another's, paired by
    seed, with a bootstrap interval; the shares that settle, collide and crash."""
    from formflight.cli.sweep_summary import sweep_summary

    sweep_summary(out, folder, numerator, denominator, as_json)


@app.command("sweep-plot", rich_help_panel=PICTURE_PANEL)
def sweep_plot_command(
    folder: Annotated[Path, typer.Argument(help="A sweep's --out folder.")],
    out_dir: Annotated[Path, typer.Option("--out", help="Folder for the PNGs.")],
    tune_dirs: Annotated[
        list[Path] | None, typer.Option("--tune", help="A tune --out folder (repeatable).")
    ] = None,
) -> None:
    """PNGs of a sweep: settling time per case and controller (box plot and empirical CDF);
    with --tune, each study's best value over trials and its parameter importances."""
    from formflight.cli.sweep_plot import sweep_plot

    sweep_plot(folder, out_dir, tune_dirs or [])


@app.command("sweep-bench", rich_help_panel=STUDY_PANEL)
def sweep_bench_command(
    scenario: Annotated[str, typer.Option(help="Built-in name or scenario file.")] = (
        "hierarchical-formation"
    ),
    runs: Annotated[int, typer.Option(help="Runs per engine and repeat.", min=1)] = 200,
    repeats: Annotated[int, typer.Option(help="Repeats of each engine.", min=1)] = 3,
    workers: Annotated[int | None, typer.Option(help="Worker processes.", min=1)] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """The same runs on the dask sweep engine and on the process pool: medians, ratio,
    and dask's cost per task."""
    import os
    import statistics

    from formflight.studies.sweep_bench import OVERHEAD_SHARE, engine_bench

    b = engine_bench(scenario, runs, repeats, workers or os.cpu_count() or 1)
    summary = {
        "runs": b.runs, "workers": b.workers, "pool_s": b.pool_s, "dask_s": b.dask_s,
        "cluster_start_s": b.cluster_start_s, "ratio": b.ratio,
        "overhead_per_run_s": b.overhead_per_run_s, "task_overhead_s": b.task_overhead_s,
        "run_s": b.run_s, "batch_for_5_percent": b.batch_for_share,
    }  # fmt: skip
    if as_json:
        sys.stdout.write(json.dumps(summary) + "\n")
        return
    med = statistics.median
    out.print(
        f"{b.runs} runs of {scenario}, {b.workers} workers, medians of {repeats}: "
        f"process pool {med(b.pool_s):.1f} s, dask {med(b.dask_s):.1f} s "
        f"(cluster start {med(b.cluster_start_s):.1f} s), ratio {b.ratio:.3f}; "
        f"dask adds {b.overhead_per_run_s * 1e3:.1f} ms per run; an empty task costs "
        f"{b.task_overhead_s * 1e3:.2f} ms of a worker, so {b.batch_for_share} run(s) per "
        f"task keep it under {OVERHEAD_SHARE:.0%} of a {b.run_s:.2f} s run",
        markup=False,
    )


@app.command("tune", rich_help_panel=STUDY_PANEL)
def tune_command(
    scenario: Annotated[str, typer.Argument(help="Built-in name or scenario file.")],
    out_dir: Annotated[Path, typer.Option("--out", help="Folder of the study and the gains.")],
    controller: Annotated[str, typer.Option(help="lqr or smc.")] = "lqr",
    trials: Annotated[int, typer.Option(help="Finished trials the study ends with.", min=1)] = (
        200
    ),
    sampler: Annotated[str, typer.Option(help="tpe, random, qmc or grid.")] = "tpe",
    seed: Annotated[int, typer.Option(help="Seeds the sampler.", min=0)] = 0,
    scheduler: Scheduler = None,
    workers: Annotated[
        int | None, typer.Option(help="Worker processes of the local cluster.", min=1)
    ] = None,
    settings: Annotated[
        list[str] | None,
        typer.Option("--set", help="KEY=VALUE: a dotted key of the scenario, laid over it."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Tune a controller's gains with optuna on dask, under the one specification of
    docs/studies.md; run again, the study goes on."""
    from formflight.cli.tune import tune

    tune(out, scenario, controller, trials, sampler, seed, out_dir, scheduler, workers,
         as_json, settings)  # fmt: skip


@app.command("reconfigure-detected", rich_help_panel=STUDY_PANEL)
def reconfigure_detected_command(
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    quick: Annotated[bool, typer.Option(help="Two small swarms instead of six.")] = False,
    seed: Annotated[int, typer.Option(help="Seeds the failure sets and the links.", min=0)] = 0,
    methods: Annotated[str, typer.Option(help="Assignment methods, comma-separated.")] = (
        "distance,time,capt,tps"
    ),
    faults: Annotated[str, typer.Option(help="engine, radio, or both.")] = "engine,radio",
    links: Annotated[str, typer.Option(help="perfect, lossy, bursty.")] = ("perfect,lossy,bursty"),
    gossip: Annotated[
        bool, typer.Option(help="Packets carry their sender's news of the others.")
    ] = True,
    processes: Processes = None,
    scheduler: Scheduler = None,
) -> None:
    """The reconfiguration benchmark with the failures in the loop: each survivor reforms
    on what it detects."""
    from formflight.cli.reconfigure_detected import reconfigure_detected

    reconfigure_detected(
        out, as_json, quick, seed, methods, faults, links, gossip, processes, scheduler
    )


@app.command("landing-sweep", rich_help_panel=STUDY_PANEL)
def landing_sweep_command(
    scenario: Annotated[str, typer.Argument(help="Built-in name or scenario file.")] = (
        "moving-platform-landing"
    ),
    speeds: Annotated[str, typer.Option(help="Comma-separated deck speeds [m/s].")] = "0,1,2,3",
    heaves: Annotated[str, typer.Option(help="Comma-separated heave amplitudes [m].")] = (
        "0,0.15,0.3,0.5"
    ),
    plants: Annotated[str, typer.Option(help="Comma-separated plants.")] = "linear,nonlinear",
    processes: Processes = None,
    scheduler: Scheduler = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Where the deck landing breaks: landed, touchdown speed and error over deck speed x heave."""
    from formflight.cli.landing import landing_sweep

    landing_sweep(out, scenario, speeds, heaves, plants, processes, as_json, scheduler)


@app.command("links-sweep", rich_help_panel=STUDY_PANEL)
def links_sweep_command(
    quick: Annotated[
        bool, typer.Option(help="A small grid and 2 heartbeat seeds (a few minutes).")
    ] = False,
    subjects: Annotated[
        str | None,
        typer.Option(help="Comma-separated scenario[:controller]; default the thesis four."),
    ] = None,
    delays: Annotated[str | None, typer.Option(help="Comma-separated delays [s].")] = None,
    losses: Annotated[str | None, typer.Option(help="Comma-separated mean losses.")] = None,
    ranges: Annotated[
        str | None, typer.Option(help="Comma-separated radio ranges [m]; '' for none.")
    ] = None,
    bursty: Annotated[
        bool, typer.Option(help="Also each loss as Gilbert-Elliott bursts of 5 packets.")
    ] = True,
    heartbeat_seeds: Annotated[
        int | None, typer.Option(help="Seeds of the heartbeat study; 0: none.", min=0)
    ] = None,
    timeouts: Annotated[
        str | None, typer.Option(help="Comma-separated heartbeat timeouts [s].")
    ] = None,
    out_dir: Annotated[
        Path | None, typer.Option("--out", help="Write links.json and the figures here.")
    ] = None,
    processes: Processes = None,
    scheduler: Scheduler = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Where it breaks: delay x loss x range for the thesis scenarios; heartbeat false alarms."""
    from formflight.cli.links import links_sweep

    links_sweep(
        out,
        err,
        quick,
        subjects,
        delays,
        losses,
        ranges,
        bursty,
        heartbeat_seeds,
        timeouts,
        out_dir,
        processes,
        as_json,
        scheduler,
    )


@app.command("reconfigure-scale", rich_help_panel=STUDY_PANEL)
def reconfigure_scale_command(
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    sizes: Annotated[str, typer.Option(help="Comma-separated numbers of drones.")] = "1000,5000",
    methods: Annotated[str, typer.Option(help="Comma-separated methods.")] = "distance,time,tps",
    dims: Annotated[int, typer.Option(help="3 (z varies) or 2 (flat).")] = 3,
    repeats: Annotated[int, typer.Option(help="Timed runs per case (median).", min=1)] = 3,
    seed: Annotated[int, typer.Option(help="Seeds the random instances.", min=0)] = 0,
) -> None:
    """Median time of distance, time and tps assignment at n = 1,000 and 5,000 (m = n)."""
    from formflight.cli.reconfigure_scale import reconfigure_scale

    reconfigure_scale(out, err, as_json, sizes, methods, dims, repeats, seed)


@app.command("bench", rich_help_panel=STUDY_PANEL)
def bench_command(
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    sizes: Annotated[
        str, typer.Option(help="Comma-separated swarm sizes.")
    ] = "1,10,100,1000,10000",
    repeats: Annotated[int, typer.Option(help="Timed runs per size (median).", min=1)] = 3,
    controller: Annotated[
        str, typer.Option(help="The law flown: lqr, smc, pid or a registered law's name.")
    ] = "lqr",
    communication: Annotated[
        str,
        typer.Option(
            help="none: the grid of independent drones; lossy: a formation over perfect "
            "and over lossy, delayed links, and the ratio."
        ),
    ] = "none",
    threads: Annotated[
        str | None,
        typer.Option(help="Comma-separated numba thread counts (e.g. 1,2): the speed-up."),
    ] = None,
    scale: Annotated[
        bool,
        typer.Option(
            "--scale",
            help="A light show: a formation flown for --scale-duration s, logs streamed to "
            "a file at each --log-hz, metrics on the way; wall, drone-steps/s, peak RSS, size.",
        ),
    ] = False,
    scale_drones: Annotated[int, typer.Option(help="Drones of --scale.", min=1)] = 5000,
    scale_duration: Annotated[
        float, typer.Option(help="Simulated seconds of --scale.", min=0.05)
    ] = 600.0,
    log_hz: Annotated[
        str, typer.Option(help="Comma-separated logging rates of --scale.")
    ] = "10,100",
    keep: Annotated[
        Path | None, typer.Option(help="Keep the --scale result files in this folder.")
    ] = None,
) -> None:
    """Drone-steps per second of the full loop and of the compiled loop alone."""
    from formflight.cli.bench_scale import bench_scale_command, bench_threads_command, number_list
    from formflight.studies.bench import bench_kernel, compile_time

    ns = number_list("--sizes", sizes)
    if communication not in ("none", "lossy"):
        raise FormflightError(f"--communication: none or lossy, not {communication!r}")
    if scale:
        rates = number_list("--log-hz", log_hz, float)
        bench_scale_command(out, err, as_json, scale_drones, scale_duration, rates, keep, repeats)
        return
    if threads is not None:
        counts = number_list("--threads", threads)
        bench_threads_command(out, err, as_json, ns, counts, repeats, controller)
        return
    if communication == "lossy":
        from formflight.cli.bench_links import bench_links_command

        bench_links_command(out, err, as_json, ns, repeats, controller, _threads())
        return
    first = compile_time(controller)
    results = []
    for n in ns:
        if not as_json:
            err.print(f"bench: {n} drones ...", markup=False)
        results.append(bench_kernel(n, repeats, controller))
    n_threads = _threads()
    if as_json:
        payload = {
            "compile_or_cache_load_s": first,
            "controller": controller,
            "threads": n_threads,
            "results": [
                r.loop.__dict__
                | {
                    "runs_wall_s": list(r.loop.runs_wall_s),
                    "kernel_drone_steps_per_s": r.kernel.drone_steps_per_s,
                    "kernel_runs_wall_s": list(r.kernel.runs_wall_s),
                    "loop_over_kernel": r.ratio,
                }
                for r in results
            ],
        }
        sys.stdout.write(json.dumps(payload) + "\n")
        return
    table = Table(
        title=f"formflight bench ({controller}, {n_threads} threads; first run {first:.2f} s)"
    )
    columns = ("drones", "drone-steps/s", "kernel alone", "loop/kernel", "dt [s]",
               "sim time [s]", "median wall [s]", "runs")  # fmt: skip
    for col in columns:
        table.add_column(escape(col), justify="right")
    for r in results:
        table.add_row(
            str(r.loop.n_drones),
            f"{r.loop.drone_steps_per_s:.3g}",
            f"{r.kernel.drone_steps_per_s:.3g}",
            f"{100 * r.ratio:.0f} %",
            f"{r.loop.dt_s:g}",
            f"{r.loop.duration_s:g}",
            f"{r.loop.median_wall_s:.3f}",
            str(r.loop.repeats),
        )
    out.print(table)


# Pictures of saved runs and the suite's report: the command bodies live in their modules.
from formflight.cli import distributed as _distributed  # noqa: E402
from formflight.cli import export as _export  # noqa: E402
from formflight.cli import report as _report  # noqa: E402
from formflight.cli import stream as _stream  # noqa: E402
from formflight.cli import viz as _viz  # noqa: E402

app.command("plot", rich_help_panel=PICTURE_PANEL)(_viz.plot_command)
app.command("animate", rich_help_panel=PICTURE_PANEL)(_viz.animate_command)
app.command("report", rich_help_panel=PICTURE_PANEL)(_report.report_command)
app.command("export", rich_help_panel=EXPORT_PANEL)(_export.export_command)
app.command("run-distributed", rich_help_panel=RUN_PANEL)(_distributed.run_distributed_command)
app.command("bench-agents", rich_help_panel=STUDY_PANEL)(_distributed.bench_agents_command)
app.command("stream", rich_help_panel=EXPORT_PANEL)(_stream.stream_command)


# Above this many bytes of logs, ``run --out`` streams them to the file (``--stream``).
STREAM_ABOVE_BYTES = 1 << 30


def _streamed_run(sc: Any, controller: str | None, out_dir: Path, summary_of: Any) -> Any:
    """Fly ``sc`` streaming its logs to ``out_dir/result.nc`` with the metrics on the way;
    ``metrics.json`` beside it, the two renamed together."""
    from formflight._atomic import atomic_paths
    from formflight.metrics.stream import RunningMetrics, file_chunks
    from formflight.simulation.stream import stream_run

    out_dir.mkdir(parents=True, exist_ok=True)
    running = RunningMetrics(sc)

    def fly(sc: Any, controller: str | None, progress: Any = None) -> Any:
        return stream_run(sc, nc, controller, progress=progress, on_chunk=running.update)

    with atomic_paths(out_dir / "result.nc", out_dir / "metrics.json") as (nc, js):
        streamed = _with_progress(sc, controller, fly)
        metrics = running.finish(streamed.result, file_chunks(nc)).to_dict()
        summary = summary_of(streamed.result, metrics)
        js.write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _threads() -> int:
    import numba

    return int(numba.get_num_threads())


def _with_progress(sc: Any, controller: str | None, run: Any) -> Any:
    """Run with a progress bar on stderr when stderr is a terminal."""
    if not sys.stderr.isatty():
        return run(sc, controller=controller)
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    with Progress(
        TextColumn(f"{sc.name}"),
        BarColumn(),
        TextColumn("{task.completed:.1f}/{task.total:.1f} s"),
        TimeRemainingColumn(),
        console=err,
        transient=True,
    ) as bar:
        task = bar.add_task("sim", total=sc.duration)
        return run(sc, controller=controller, progress=lambda t, d: bar.update(task, completed=t))


def _print_metrics(summary: dict[str, Any]) -> None:
    swarm = summary["metrics"]["swarm"]
    table = Table(title=f"{summary['scenario']} ({summary['controller']}, seed {summary['seed']})")
    table.add_column("swarm metric")
    table.add_column("value", justify="right")
    for key, value in swarm.items():
        table.add_row(key, fmt(value))
    out.print(table)
    drones = summary["metrics"]["drones"]
    if not drones:
        return
    columns = {
        "status": "status",
        "settling_time_s": "settle [s]",
        "overshoot_pct": "over [%]",
        "rms_error_m": "rms err [m]",
        "final_error_m": "final err [m]",
        "distance_m": "dist [m]",
        "rotor_energy_j": "energy [J]",
    }
    per = Table(title="per drone" + (" (first 20)" if len(drones) > 20 else ""))
    per.add_column("id")
    for title in columns.values():
        per.add_column(escape(title), justify="right")
    for d in drones[:20]:
        per.add_row(d["id"], *(fmt(d[k]) for k in columns))
    out.print(per)
