"""``formflight bench --scale``: a light show's flight on one machine, streamed to disk.

A light show (``show_scenario``, ours): ``n`` drones in the slots of a
generated ``shell`` (``planning.formations.generate_formation``, 2 m
neighbours, centred 60 m up), each flying its own waypoints as a show's
drones do, a wave: every ``WAVE_PERIOD`` seconds each drone steps 1 m up or
down, the drones of alternate slots in opposite phase. It flies for
``duration`` seconds, the waypoint planner at 20 Hz, its logs written to a
result file as it flies (``simulation.stream.stream_run``) and all its metrics
accumulated on the way (``metrics.stream.RunningMetrics``). Reported per
logging rate: wall time of the flight, drone-steps per second, wall time of
the metrics, peak resident memory of the process and the file's size.

Each configuration flies in a fresh process (``python -m
formflight.studies.flight_scale``), so the peaks of two configurations do not
mix; ``ru_maxrss`` of that process is the peak. The file is removed afterwards
unless a folder to keep it in is given.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from formflight.errors import FormflightError

if TYPE_CHECKING:
    from formflight.io.scenario import Scenario

# Bytes per drone and sample of the four logs: 24 float64.
_BYTES_PER_DRONE_SAMPLE = 24 * 8
# Disk left free beside the file [bytes].
_DISK_MARGIN = 4 << 30
# The show's wave: a 1 m step up or down every this many seconds (ours).
WAVE_PERIOD = 20.0
SPACING = 2.0
CENTRE_HEIGHT = 60.0


def show_scenario(n: int, duration: float, dt_log: float) -> Scenario:
    """The light show of the module docstring: n drones, ``duration`` [s], logs every ``dt_log``."""
    from formflight.io.scenario import scenario_from_dict
    from formflight.planning.formations import generate_formation
    from formflight.studies.bench import _simulation

    slots = generate_formation("shell", n, SPACING, branching=max(1, n - 1)).slots
    slots = slots - slots.mean(axis=0) + (0.0, 0.0, CENTRE_HEIGHT)
    times = np.arange(0.2, duration, WAVE_PERIOD)
    drones = []
    for i, slot in enumerate(slots):
        up = (np.arange(times.size) + i) % 2 == 0
        points = [
            {"time": float(t), "position": [float(slot[0]), float(slot[1]), float(slot[2] + u)]}
            for t, u in zip(times, up, strict=True)
        ]
        drones.append({"initial_position": slot.tolist(), "waypoints": points})
    tables = {
        "schema_version": 1,
        "name": f"light-show-{n}",
        "duration": duration,
        "simulation": _simulation(dt_log),
        "drones": {"list": drones},
    }
    return scenario_from_dict(tables, source=f"<light show {n}>")


@dataclass(frozen=True)
class ScaleFlight:
    """One streamed flight."""

    n_drones: int
    duration_s: float
    log_hz: float
    samples: int
    wall_s: float
    drone_steps_per_s: float
    metrics_s: float
    metrics_in_run_s: float
    peak_rss_bytes: int
    file_bytes: int
    min_separation_m: float
    collisions: int

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        return asdict(self)


def expected_file_bytes(n: int, duration: float, log_hz: float) -> int:
    """About the size of the result file [bytes]: the four logs."""
    return int((round(duration * log_hz) + 1) * n * _BYTES_PER_DRONE_SAMPLE)


def warm_up() -> None:
    """Load (or compile) the serial and parallel loops and the metrics' compiled code, untimed."""
    from formflight.metrics.stream import RunningMetrics
    from formflight.result import LogChunk
    from formflight.simulation.run import run
    from formflight.studies.bench import grid_scenario

    run(grid_scenario(1, 0.25))
    scenario = grid_scenario(400, 0.25)  # 20,000 drone-steps a call: the parallel loop
    result = run(scenario)
    # The streamed metrics on the arrays' kinds the stream gives them: every kernel loaded.
    running = RunningMetrics(scenario)
    logs = (result.states, result.setpoints, result.inputs, result.rotor_thrusts)
    running.update(LogChunk(0, result.time, *logs))
    running.finish(result, lambda *names, **samples: iter(()))


def fly(n: int, duration: float, log_hz: float, folder: Path) -> ScaleFlight:
    """Fly, stream and summarize one configuration in this process (see the module docstring)."""
    from formflight.metrics.stream import RunningMetrics, file_chunks
    from formflight.simulation.stream import stream_run

    scenario = show_scenario(n, duration, 1.0 / log_hz)
    warm_up()
    path = folder / f"scale-{n}-{log_hz:g}hz.nc"
    running = RunningMetrics(scenario)
    in_run = [0.0]

    def on_chunk(chunk: Any) -> None:
        t0 = time.perf_counter()
        running.update(chunk)
        in_run[0] += time.perf_counter() - t0

    t0 = time.perf_counter()
    streamed = stream_run(scenario, path, on_chunk=on_chunk)
    wall = time.perf_counter() - t0 - in_run[0]
    t1 = time.perf_counter()
    metrics = running.finish(streamed.result, file_chunks(path))
    after = time.perf_counter() - t1
    steps = n * round(duration / scenario.simulation.dt_physics)
    return ScaleFlight(
        n_drones=n,
        duration_s=duration,
        log_hz=log_hz,
        samples=streamed.samples,
        wall_s=wall,
        drone_steps_per_s=steps / wall,
        metrics_s=in_run[0] + after,
        metrics_in_run_s=in_run[0],
        # Linux reports kilobytes.
        peak_rss_bytes=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
        file_bytes=os.stat(path).st_size,
        min_separation_m=metrics.swarm.min_separation_m,
        collisions=metrics.swarm.collisions,
    )


def fly_in_child(n: int, duration: float, log_hz: float, keep: Path | None = None) -> ScaleFlight:
    """``fly`` in a fresh Python process; the file goes to ``keep`` or a scratch folder.

    Raises
    ------
    FormflightError
        Too little free disk for the file, or the child failed.
    """
    folder = keep if keep is not None else Path.cwd() / f".formflight-scale-{os.getpid()}"
    folder.mkdir(parents=True, exist_ok=True)
    need = expected_file_bytes(n, duration, log_hz) + _DISK_MARGIN
    free = shutil.disk_usage(folder).free
    try:
        if free < need:
            raise FormflightError(
                f"bench --scale: {log_hz:g} Hz needs {need / 1e9:.1f} GB free in {folder}, "
                f"{free / 1e9:.1f} GB are"
            )
        command = [sys.executable, "-m", "formflight.studies.flight_scale"]
        command += [str(n), str(duration), str(log_hz), str(folder)]
        done = subprocess.run(command, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            last = (done.stderr.strip().splitlines() or ["no output"])[-1]
            raise FormflightError(f"bench --scale: the flight at {log_hz:g} Hz failed: {last}")
        return ScaleFlight(**json.loads(done.stdout.strip().splitlines()[-1]))
    finally:
        if keep is None:
            shutil.rmtree(folder, ignore_errors=True)


def _main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="One streamed flight of formflight bench --scale.")
    parser.add_argument("n", type=int)
    parser.add_argument("duration", type=float)
    parser.add_argument("log_hz", type=float)
    parser.add_argument("folder", type=Path)
    a = parser.parse_args(argv)
    result = fly(a.n, a.duration, a.log_hz, a.folder)
    sys.stdout.write(json.dumps(result.to_dict()) + "\n")


if __name__ == "__main__":
    _main()
