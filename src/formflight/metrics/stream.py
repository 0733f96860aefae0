"""Every metric of ``summarize``, out of core: fed chunk by chunk, during a run or from a file.

``RunningMetrics.update`` takes each ``LogChunk`` in time order (``stream_run``'s
``on_chunk``, or ``file_chunks``) and keeps per drone only running sums, extremes
and the last sample, plus the (T,) series the failure metrics need: distance,
kinetic and rotor energy, the tracking error, the step response (settling,
rise, overshoot; ``accumulate.track_step``), separation and collisions (a
neighbour list on a cell list, ``metrics.cells``), the healthy and failed
drones' separations. ``finish`` reads samples again only where the end
decides what they mean: the failure metrics' formation error, measured against
the planner's final slots, from the detection on; and the step response of a
drone whose setpoint changed after its step sample (by less than
``SETPOINT_TOL``, or after a fixed ``step_time``), from its step to that change.

The results equal ``summarize``'s on the same run: counts, minima, maxima,
indices and times exactly; sums and means (distance, energy, RMS error, mean
kinetic energy) to within a few units in the last place, as numpy sums a whole
array in another order (pairwise) than chunk by chunk.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numpy as np

from formflight.dynamics import layout as L
from formflight.dynamics.params import QuadParams
from formflight.errors import InvalidArgumentError
from formflight.io.plants import flown_plants
from formflight.io.results import LOG_VARIABLES
from formflight.io.scenario import Scenario, scenario_of
from formflight.metrics import accumulate, cells, energy
from formflight.metrics.communication import link_metrics, shape_until, tree_links
from formflight.metrics.failure import (
    FAULTS,
    FailureMetrics,
    _formation_setup,
    _reformation_time,
    detection_summary,
)
from formflight.metrics.landing import landing_metrics
from formflight.metrics.step import SETPOINT_TOL, StepMetrics
from formflight.metrics.summary import (
    Metrics,
    SwarmMetrics,
    _nanmax,
    _swarm_settling,
    collision_distance_of,
    drone_metrics,
)
from formflight.result import CRASHED, DIVERGED, LANDED, LogChunk, SimResult

# Yields the samples once more: ``again(names, start=0, stop=None)``, only the variables
# named (the others have no columns) of samples ``start`` to before ``stop``.
Chunks = Callable[..., Iterator[LogChunk]]


class _Pairs:
    """Least distance and contact episodes of one set of drones, chunk by chunk
    (``separation.separation_over_time`` and ``collision_count``, by the cell list)."""

    def __init__(self, distance: float) -> None:
        self.distance = distance
        self.least = math.inf
        self.count = 0
        self.memory: cells.PairMemory | None = None

    def update(self, points: np.ndarray) -> None:
        least, onsets, self.memory = cells.scan_samples(points, self.distance, self.memory)
        self.least = min(self.least, float(least.min(initial=np.inf)))
        self.count += onsets


class RunningMetrics:
    """``summarize``'s metrics from the samples in chunks.

    Parameters
    ----------
    scenario : Scenario
        The scenario flown (drones, plants, failures, metrics settings).
    collision_distance : float, optional
        As for ``summarize``.
    plants : sequence of N QuadParams, optional
        Each drone's plant as flown; default ``flown_plants(scenario)``.
    """

    def __init__(
        self,
        scenario: Scenario,
        collision_distance: float | None = None,
        plants: Sequence[QuadParams] | None = None,
    ) -> None:
        self.scenario = scenario
        n = scenario.n_drones
        self.n = n
        plants = list(flown_plants(scenario) if plants is None else plants)
        self.collision_distance = collision_distance_of(scenario, collision_distance, plants)
        self._mass = np.array([q.mass for q in plants])
        self._inertia = np.array([[q.jx, q.jy, q.jz] for q in plants])
        self.samples = 0
        self._first_pos = np.full((n, 3), np.nan)
        self._sums, self._last = accumulate.new_sums(n)
        self.pairs = _Pairs(self.collision_distance)
        sim = scenario.simulation
        n_log = round(scenario.duration / sim.dt_control) // round(sim.dt_log / sim.dt_control) + 1
        time = np.arange(n_log) * sim.dt_log
        band = scenario.metrics.settling_band
        self._step = _StepSearch(n, time, scenario.metrics.step_time, band)
        self._power_scale = energy.rotor_power_scale(plants)
        # The drones with a scheduled fault: known from the scenario, as the events say.
        faulty = {f.drone for f in scenario.rotor_failures if f.time <= scenario.duration}
        faulty |= {f.drone for f in scenario.radio_failures if f.time <= scenario.duration}
        self.truth = np.array(sorted(faulty), dtype=int)
        self.healthy = np.setdiff1d(np.arange(n), self.truth)
        self.healthy_pairs = _Pairs(self.collision_distance)
        self.to_failed_min = math.inf
        self._close_failed: np.ndarray | None = None
        self.collisions_with_failed = 0
        # The tree's shape error per sample (sum of squares over the followers), for links.
        self._tree = tree_links(scenario) if scenario.communication is not None else None
        self._gap2: list[np.ndarray] = []

    def update(self, chunk: LogChunk) -> None:
        """Take the next samples (they must follow the last ones)."""
        if chunk.first != self.samples:
            raise InvalidArgumentError(f"chunk starts at sample {chunk.first}, not {self.samples}")
        m = chunk.time.size
        if m == 0:
            return
        pos = L.pos(chunk.states)
        if self.samples == 0:
            self._first_pos = pos[0].copy()
        states = np.ascontiguousarray(chunk.states)
        setpoints = np.ascontiguousarray(chunk.setpoints)
        accumulate.accumulate(
            states,
            setpoints,
            np.ascontiguousarray(chunk.rotor_thrusts),
            np.ascontiguousarray(chunk.time, dtype=float),
            self._last,
            self._mass,
            self._inertia,
            self._power_scale,
            self._sums,
        )
        if self._tree is not None:
            child, parent, offset = self._tree
            gap = pos[:, child] - pos[:, parent] - offset
            self._gap2.append(np.sum(gap * gap, axis=-1))
        self._step.update(chunk.first, states, setpoints)
        self.pairs.update(pos)
        if self.truth.size:
            self._failure_samples(pos)
        self.samples += m

    def _failure_samples(self, pos: np.ndarray) -> None:
        healthy = pos[:, self.healthy]
        self.healthy_pairs.update(healthy)
        # (M, F, H): failed-major, as failure.py concatenates them.
        to_failed = np.linalg.norm(healthy[:, None, :, :] - pos[:, self.truth, None, :], axis=-1)
        close = (to_failed < self.collision_distance).reshape(pos.shape[0], -1)
        self.to_failed_min = float(np.nanmin(to_failed, initial=self.to_failed_min))
        if self._close_failed is None:  # a pair close at the first sample counts once
            self.collisions_with_failed += int(close[0].sum())
        else:
            close = np.concatenate((self._close_failed[None], close))
        self.collisions_with_failed += int((close[1:] & ~close[:-1]).sum())
        self._close_failed = close[-1].copy()

    def finish(self, result: SimResult, again: Chunks) -> Metrics:
        """The metrics, ``summarize``'s fields.

        ``result`` is the run's outcome (its log arrays may be empty); ``again``
        (``Chunks``) yields samples once more, asked only for those the end decides
        on (the module docstring says which; often none).
        """
        n, t_count = self.n, self.samples
        step = self._step.finish(again, result.time, result.settling_band)
        pos_first, pos_last = self._first_pos, self._last[:, :3]
        distance, err2, kinetic_sum, kinetic_max, rotor_energy, final_err = self._sums
        efficiency = energy.energy_efficiency(np.stack((pos_first, pos_last)), rotor_energy)
        kinetic_mean = kinetic_sum / t_count
        status = np.asarray(result.status)
        drones = drone_metrics(
            result,
            step,
            rms_error=np.sqrt(err2 / t_count),
            final_error=final_err,
            distance=distance,
            mean_kinetic_energy=kinetic_mean,
            max_kinetic_energy=kinetic_max,
            rotor_energy=rotor_energy,
            energy_efficiency=efficiency,
        )
        settling, mean_settling = _swarm_settling(step)
        total_energy = float(rotor_energy.sum())
        displacement = float(np.linalg.norm(pos_last - pos_first, axis=-1).sum())
        swarm = SwarmMetrics(
            n_drones=n,
            settling_time_s=settling,
            mean_settling_time_s=mean_settling,
            max_overshoot_pct=_nanmax(np.asarray(step.overshoot_pct)),
            rms_error_m=float(np.sqrt(err2.sum() / (t_count * n))),
            max_final_error_m=float(final_err.max()),
            min_separation_m=self.pairs.least,
            collisions=self.pairs.count,
            collision_distance_m=float(self.collision_distance),
            distance_m=float(distance.sum()),
            rotor_energy_j=total_energy,
            energy_efficiency_m_per_kj=(
                displacement / total_energy * 1e3 if total_energy > 0 else math.nan
            ),
            mean_kinetic_energy_j=float(kinetic_sum.sum() / (t_count * n)),
            landed=int(np.sum(status == LANDED)),
            crashed=int(np.sum((status == CRASHED) | (status == DIVERGED))),
        )
        failure = None
        if any(e.kind in FAULTS for e in result.events):
            failure = self._failure(result, again)
        landing = None
        scenario = self.scenario
        if scenario.deck is not None:
            pads = [d.pad for d in scenario.drones]
            if all(p is not None for p in pads):
                landing = landing_metrics(result, np.array(pads))
        shape_error = None
        if self._tree is not None and result.links is not None:
            gap2 = np.concatenate(self._gap2)[result.time < shape_until(result)]
            shape_error = float(np.sqrt(np.mean(gap2))) if gap2.size else math.nan
        return Metrics(
            swarm=swarm,
            drones=drones,
            failure=failure,
            landing=landing,
            links=link_metrics(result, shape_error if self._tree is not None else math.nan),
        )

    def _failure(self, result: SimResult, again: Chunks) -> FailureMetrics:
        detection = detection_summary(result)
        setup = _formation_setup(result, detection.moves, detection.failed)
        time = np.arange(self.samples) * self.scenario.simulation.dt_log
        if setup is None:
            error = np.zeros(0)
        else:
            members, leader, want = setup
            # Only the samples from the detection on decide the reformation time (the
            # earlier ones, NaN here, cannot), and the last the error after: those are read.
            from_detection = np.flatnonzero(time >= detection.t_detect - 1e-9)
            start = int(from_detection[0]) if from_detection.size else self.samples - 1
            error = np.full(self.samples, np.nan)
            for chunk in again(("states",), start=start):
                pos = L.pos(chunk.states)
                rel = pos[:, members] - pos[:, leader]
                rows = slice(chunk.first, chunk.first + pos.shape[0])
                error[rows] = np.linalg.norm(rel - want, axis=-1).max(axis=1)
        reform = _reformation_time(time, error, detection.t_detect, detection.threshold, 1.0)
        return detection.metrics(
            reformation_time=reform,
            error_after=float(error[-1]) if error.size else math.nan,
            min_separation_healthy=self.healthy_pairs.least,
            min_separation_to_failed=self.to_failed_min,
            collisions_healthy=self.healthy_pairs.count,
            collisions_with_failed=self.collisions_with_failed,
        )


class _StepSearch:
    """``step.step_metrics`` of all drones out of core (as ``_step_arrays`` computes them).

    ``update`` finds each drone's step and measures its response on the way
    (``accumulate.track_step``); ``finish`` reads again only the samples a drone
    whose setpoint changed after its step sample lacks: from the step to that change.
    """

    def __init__(self, n: int, time: np.ndarray, step_time: float | None, band: float) -> None:
        self.step_time = step_time
        self.band = band
        self.k_fixed = None if step_time is None else int(np.searchsorted(time, step_time - 1e-9))
        fixed = -1 if self.k_fixed is None else self.k_fixed
        self.track, self.response = accumulate.new_step(n, fixed)

    def update(self, first: int, states: np.ndarray, setpoints: np.ndarray) -> None:
        """Take samples ``first ..``: states ``(M, N, 12)`` and setpoints ``(M, N, 4)``."""
        accumulate.track_step(
            states,
            setpoints,
            first,
            -1 if self.k_fixed is None else self.k_fixed,
            self.band,
            self.track,
            self.response,
        )

    def finish(self, again: Chunks, t: np.ndarray, band: float) -> StepMetrics:
        t_count, k_fixed, track = t.size, self.k_fixed, self.track
        if k_fixed is not None and not 0 <= k_fixed < t_count:
            raise InvalidArgumentError(
                f"{self.step_time} s is outside the samples, [{t[0]:g}, {t[-1]:g}] s",
                key="metrics.step_time",
            )
        if band != self.band:
            raise InvalidArgumentError(
                f"the run's settling band {band:g} is not its scenario's {self.band:g}",
                key="metrics.settling_band",
            )
        k, size, safe = track.k, track.size, track.safe
        valid = size > SETPOINT_TOL
        response = self.response
        # Measured on the way from the last change of the setpoint: a drone whose setpoint
        # changed after its step sample lacks the samples from its step to that change.
        lacking = valid & (track.segment > k)
        if lacking.any():
            start = np.where(lacking, k, 0)
            stop = np.where(lacking, track.segment, 0)
            early = accumulate.new_response(k.size)
            for chunk in again(("states",), start=int(start.min()), stop=int(stop.max())):
                accumulate.measure(
                    np.ascontiguousarray(chunk.states), chunk.first, start, stop, band, track, early
                )
            response = accumulate.Response(
                np.where(response.last_out >= 0, response.last_out, early.last_out),
                np.where(early.first_low >= 0, early.first_low, response.first_low),
                np.where(early.first_high >= 0, early.first_high, response.first_high),
                np.maximum(early.peak, response.peak),
            )
        last_out, first_lo, first_hi, peak = response
        settled = np.where(last_out >= 0, last_out + 1, k)
        settled_ok = valid & (settled < t_count)
        settled_at = np.where(settled_ok, t[np.minimum(settled, t_count - 1)], np.nan)
        step_at = np.where(valid, t[k], np.nan)

        def first_time(first: np.ndarray) -> np.ndarray:
            return np.where(first >= 0, t[np.maximum(first, 0)], np.nan)

        rise = first_time(first_hi) - first_time(first_lo)
        overshoot = 100.0 * np.maximum(peak - size, 0.0) / safe
        nan = np.full(k.size, np.nan)
        return StepMetrics(
            step_at,
            settled_at - step_at,
            settled_at,
            np.where(valid, rise, nan),
            np.where(valid, overshoot, nan),
        )


def file_chunks(path: str | Path, chunk_samples: int = 256) -> Chunks:
    """A function that yields a result file's samples as ``LogChunk``s, ``chunk_samples`` at a time.

    Reads through netCDF4 slice by slice, so a file of any size takes bounded memory;
    called with a tuple of variable names, it reads only those (the others have no
    columns), and with ``start`` and ``stop``, only samples ``start`` to before ``stop``.
    """
    import netCDF4

    def chunks(
        names: tuple[str, ...] = LOG_VARIABLES, start: int = 0, stop: int | None = None
    ) -> Iterator[LogChunk]:
        with netCDF4.Dataset(path, "r") as nc:
            nc.set_auto_maskandscale(False)
            total = nc.dimensions["time"].size
            end = total if stop is None else min(stop, total)
            n = nc.dimensions["drone"].size
            for a in range(max(start, 0), end, chunk_samples):
                b = min(end, a + chunk_samples)
                arrays = [
                    np.asarray(nc[name][a:b], dtype=float)
                    if name in names
                    else np.empty((b - a, n, 0))
                    for name in LOG_VARIABLES
                ]
                yield LogChunk(a, np.asarray(nc["time"][a:b], dtype=float), *arrays)

    return chunks


def summarize_file(
    path: str | Path, collision_distance: float | None = None, chunk_samples: int = 256
) -> Metrics:
    """``summarize`` of a result file of any size, reading it in chunks, in one pass (and
    the few samples ``RunningMetrics.finish`` needs again).

    Examples
    --------
    >>> import formflight
    >>> from formflight.metrics.stream import summarize_file
    >>> scenario = formflight.load_scenario("step-response").replace(duration=4.0)
    >>> path = formflight.save(formflight.run(scenario), "result.nc")
    >>> summarize_file(path).swarm.collisions
    0
    """
    from formflight.io.results import load_outcome

    head = load_outcome(path)
    scenario = scenario_of(head)
    if scenario is None:
        from formflight.errors import ResultFileError

        raise ResultFileError(f"{path}: its scenario text does not load")
    running = RunningMetrics(scenario, collision_distance, head.plant)
    chunks = file_chunks(path, chunk_samples)
    for chunk in chunks():
        running.update(chunk)
    return running.finish(head, chunks)
