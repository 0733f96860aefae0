"""Where it breaks: the thesis scenarios flown over worse and worse links (docs/communication.md).

**The sweep.** Each subject (a built-in scenario and a controller) is flown
once with perfect links (no ``[communication]`` table: the baseline) and once
per :class:`LinkPoint` of a :class:`Grid`: every delay with every independent
(Bernoulli) loss, every delay with every bursty loss of the same mean
(Gilbert-Elliott, :func:`gilbert_elliott`), and a separate range sweep at
zero delay and loss. A point's link keys replace the scenario's own; its
contact rules and send rate are the scenario's (the defaults where it has no
table). Each run is judged on what breaks (:data:`CRITERIA`, our thresholds):

- ``collision``: two drones closer than the collision distance (the swarm's
  ``collisions`` metric);
- ``settling``: *settling lost*: the swarm never settles, settles more than
  :data:`SETTLING_MARGIN` (25 %) later than with perfect links, or some healthy
  drone ends more than :data:`DRIFT_LIMIT_M` (0.25 m, the tuning specification's
  end tolerance) from where it ends with perfect links (a follower that holds
  or lands because it hears nothing has no step to settle from, so the
  settling time alone would pass it). Judged only where the baseline settles;
- ``touchdown``: a drone touches the deck faster than
  :data:`TOUCHDOWN_LIMIT_MPS` (0.3 m/s) relative to it, or does not land on
  it. Judged only for a scenario with a deck;
- ``false_alarm``: a healthy drone declared failed or silent (the failure
  metrics' ``false_alarms``; in a run without a fault every ``failure_detected``
  or ``radio_lost`` event), or the drone that fails declared before its fault
  (a negative ``detection_delay_s``: it was healthy then). Judged only where
  the scenario detects failures;
- ``missed``: the scheduled fault never detected. Judged only with a fault.

The *breaking point* of a criterion along an axis (:func:`breaking_points`)
is the first tested value, from the benign end, at which it fails: the
smallest delay (no loss), the smallest Bernoulli or bursty loss (no delay),
the largest range (no delay, no loss).

**The heartbeat study** (:func:`heartbeat_jobs`, :func:`heartbeat_summary`):
``radio-failure`` with its fault and without it (no radio failure: every
detection is false), its 20 ms delay and jitter kept and its loss replaced by
10 % and 30 % mean loss, bursty (mean burst :data:`BURST_LENGTH` packets) or
independent, for several heartbeat timeouts and seeds: how often a healthy
drone is declared dead, and after how long the silent drone is found.

Runs are independent and spread over the studies' dask cluster by ``studies.runner.map_runs``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import platform
import statistics
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from formflight.errors import FormflightError
from formflight.io.scenario import Scenario, load_scenario
from formflight.io.schema import BurstSpec, CommunicationSpec
from formflight.metrics.jsonable import json_ready
from formflight.studies.runner import map_runs

# Judging thresholds (ours; the module docstring says why each).
SETTLING_MARGIN = 0.25
DRIFT_LIMIT_M = 0.25
TOUCHDOWN_LIMIT_MPS = 0.3
# Gilbert-Elliott bursts of 5 packets on average (p_good = 0.2), all lost in the bad state.
BURST_LENGTH = 5.0

CRITERIA: dict[str, str] = {
    "collision": "two drones closer than the collision distance",
    "settling": (
        "never settles, settles more than 25 % later than with perfect links, or a healthy "
        "drone ends more than 0.25 m from where it ends with perfect links"
    ),
    "touchdown": "a touchdown faster than 0.3 m/s relative to the deck, or a drone not landed",
    "false_alarm": "a healthy drone declared failed or silent (the faulty one before its fault)",
    "missed": "the scheduled fault never detected",
}
# One letter per criterion, for the grid's cells (tables and plots).
LETTER = {"collision": "C", "settling": "S", "touchdown": "T", "false_alarm": "A", "missed": "M"}
AXES = ("delay", "loss", "bursty loss", "range")
AXIS_UNIT = {"delay": "s", "loss": "", "bursty loss": "", "range": "m"}


# ---------------------------------------------------------------- links


def gilbert_elliott(mean_loss: float, burst_length: float = BURST_LENGTH) -> BurstSpec:
    """The Gilbert chain losing ``mean_loss`` of the packets in bursts of ``burst_length``.

    Every packet is lost in the bad state and none in the good one, so the
    mean loss is the bad state's stationary share and the mean burst is the
    bad state's mean stay:

    .. math::

        p_{good} = 1 / L, \\qquad
        \\bar{\\ell} = \\frac{p_{bad}}{p_{bad} + p_{good}}
        \\;\\Rightarrow\\; p_{bad} = \\frac{\\bar{\\ell}\\, p_{good}}{1 - \\bar{\\ell}}

    Parameters
    ----------
    mean_loss : float
        Stationary loss probability, in [0, 1).
    burst_length : float
        Mean number of packets lost in a row, at least 1.
    """
    if not 0.0 <= mean_loss < 1.0:
        raise FormflightError(f"gilbert_elliott: mean_loss {mean_loss!r} is not in [0, 1)")
    if burst_length < 1.0:
        raise FormflightError(f"gilbert_elliott: burst_length {burst_length!r} is below 1")
    p_good = 1.0 / burst_length
    return BurstSpec(
        p_bad=mean_loss * p_good / (1.0 - mean_loss), p_good=p_good, loss_good=0.0, loss_bad=1.0
    )


@dataclass(frozen=True)
class LinkPoint:
    """One link quality: delay [s], jitter [s], mean loss (bursty or not), range [m].

    ``range`` None is no limit; the range is a hard edge (``range_soft`` = ``range``).
    """

    delay: float = 0.0
    loss: float = 0.0
    bursty: bool = False
    range: float | None = None
    jitter: float = 0.0

    def communication(self, base: CommunicationSpec | None = None) -> CommunicationSpec:
        """``[communication]`` with this point's links and ``base``'s other keys.

        Overrides of ``base`` (``[[communication.drones]]``, ``[[communication.links]]``)
        are dropped: the point sets every link.
        """
        keep = {} if base is None else base.model_dump(exclude={"drones", "links", "burst"})
        keep |= {
            "delay": self.delay,
            "jitter": self.jitter,
            "range": self.range,
            "range_soft": None,
            "loss": 0.0 if self.bursty else self.loss,
            "burst": gilbert_elliott(self.loss) if self.bursty and self.loss > 0 else None,
        }
        return CommunicationSpec(**keep)

    @property
    def label(self) -> str:
        """``delay 0.1 s, bursty loss 0.3``: the point in words."""
        parts = [f"delay {self.delay:g} s"]
        if self.jitter:
            parts.append(f"jitter {self.jitter:g} s")
        parts.append(f"{'bursty ' if self.bursty else ''}loss {self.loss:g}")
        if self.range is not None:
            parts.append(f"range {self.range:g} m")
        return ", ".join(parts)


def with_links(
    scenario: Scenario, point: LinkPoint | None, heartbeat_timeout: float | None = None
) -> Scenario:
    """``scenario`` over the links of ``point`` (None: perfect links, no table).

    ``heartbeat_timeout`` [s], if given, replaces the table's.
    """
    if point is None:
        return scenario.replace(communication=None)
    comm = point.communication(scenario.communication)
    if heartbeat_timeout is not None:
        comm = CommunicationSpec.model_validate(
            comm.model_dump() | {"heartbeat_timeout": heartbeat_timeout}
        )
    return scenario.replace(communication=comm)


@dataclass(frozen=True)
class Grid:
    """The sweep's axes: delays [s] x mean losses, bursty too, and a range sweep [m]."""

    delays: tuple[float, ...]
    losses: tuple[float, ...]
    ranges: tuple[float, ...] = ()
    bursty: bool = True

    def points(self) -> list[LinkPoint]:
        """Every delay with every loss (independent, then bursty), then every range.

        Zero loss is one point, not bursty; a range point has no delay and no loss.
        """
        kinds = (False, True) if self.bursty else (False,)
        pts = [
            LinkPoint(delay=d, loss=loss, bursty=b)
            for b in kinds
            for loss in self.losses
            if not (b and loss == 0.0)
            for d in self.delays
        ]
        return pts + [LinkPoint(range=r) for r in self.ranges]


QUICK_GRID = Grid(delays=(0.0, 0.1, 0.3), losses=(0.0, 0.3), ranges=(2.0,))
FULL_GRID = Grid(
    delays=(0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 1.0),
    losses=(0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8),
    ranges=(8.0, 4.0, 3.0, 2.5, 2.0, 1.5, 1.0),
)
# The report's short suite: one subject, two delays, two independent losses.
TINY_GRID = Grid(delays=(0.0, 0.3), losses=(0.0, 0.3), bursty=False)


# ---------------------------------------------------------------- runs


@dataclass(frozen=True)
class Subject:
    """A scenario and the controller it is flown with; ``duration`` [s] shortens it."""

    scenario: str
    controller: str
    duration: float | None = None

    @property
    def label(self) -> str:
        """``hierarchical-formation/lqr``."""
        return f"{self.scenario}/{self.controller}"


SUBJECTS = (
    Subject("hierarchical-formation", "lqr"),
    Subject("hierarchical-formation", "smc"),
    Subject("moving-platform-landing", "lqr"),
    Subject("engine-failure", "lqr"),
)


@dataclass(frozen=True)
class Outcome:
    """What one run did, as the judging needs it (NaN where undefined).

    Attributes
    ----------
    subject : str
        ``Subject.label``.
    point : LinkPoint or None
        The links; None for perfect links.
    seed, heartbeat_timeout, fault : int, float or None, bool
        The run's seed, the heartbeat timeout if the study set one, and whether
        the scenario's scheduled faults were kept.
    n_drones, healthy : int
        Drones, and those without a scheduled fault.
    duration_s : float
    settling_time_s : float
        The swarm's settling time (``metrics.swarm``).
    collisions, crashed, landed : int
    max_touchdown_speed_mps : float
    false_alarms : int
        Detections of drones without a scheduled fault.
    detection_delay_s : float
        From the first fault to its detection (NaN: none, or no fault).
    delivery_ratio : float
    final_positions : ndarray (N, 3)
        Where each drone ends [m]; NaN for a drone with a scheduled fault.
    lands, detects, has_fault : bool
        The scenario has a deck, runs the failure detector, schedules a fault.
    alarm_times_s : tuple of float
        When each false alarm was raised [s].
    """

    subject: str
    point: LinkPoint | None
    seed: int
    heartbeat_timeout: float | None
    fault: bool
    n_drones: int
    healthy: int
    duration_s: float
    settling_time_s: float
    collisions: int
    crashed: int
    landed: int
    max_touchdown_speed_mps: float
    false_alarms: int
    detection_delay_s: float
    delivery_ratio: float
    final_positions: np.ndarray = field(repr=False, compare=False)
    lands: bool = False
    detects: bool = False
    has_fault: bool = False
    alarm_times_s: tuple[float, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON (no final positions), NaN as None."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        del d["final_positions"]
        d["point"] = None if self.point is None else dataclasses.asdict(self.point)
        d["alarm_times_s"] = list(self.alarm_times_s)
        return json_ready(d)


def _number(value: Any) -> float:
    return math.nan if value is None else float(value)


def outcome_of(
    result: Any,
    subject: Subject,
    point: LinkPoint | None,
    heartbeat_timeout: float | None = None,
    fault: bool = True,
) -> Outcome:
    """The :class:`Outcome` of a flown ``result`` (``simulation.run``'s ``SimResult``)."""
    from formflight.io.scenario import scenario_of
    from formflight.metrics import summarize
    from formflight.metrics.failure import FAULTS
    from formflight.planning.recovery import FAILURE_DETECTED, RADIO_LOST

    swarm = summarize(result).to_dict()["swarm"]
    scenario = scenario_of(result)
    faults = sorted({e.drone for e in result.events if e.kind in FAULTS})
    alarms = [
        e.time
        for e in result.events
        if e.kind in (FAILURE_DETECTED, RADIO_LOST) and e.drone not in faults
    ]
    final = np.array(result.positions[-1], dtype=float)
    final[faults] = np.nan
    return Outcome(
        subject=subject.label,
        point=point,
        seed=int(result.seed),
        heartbeat_timeout=heartbeat_timeout,
        fault=fault,
        n_drones=int(result.n_drones),
        healthy=int(result.n_drones) - len(faults),
        duration_s=float(result.time[-1]),
        settling_time_s=_number(swarm.get("settling_time_s")),
        collisions=int(swarm["collisions"]),
        crashed=int(swarm["crashed"]),
        landed=int(swarm["landed"]),
        max_touchdown_speed_mps=_number(swarm.get("max_touchdown_speed_mps")),
        # The failure metrics' count where there is a fault; the same definition without.
        false_alarms=int(swarm.get("false_alarms", len(alarms))),
        detection_delay_s=_number(swarm.get("detection_delay_s")),
        delivery_ratio=_number(swarm.get("delivery_ratio")),
        final_positions=final,
        lands=scenario is not None and scenario.deck is not None,
        detects=scenario is not None and scenario.failure_detection is not None,
        has_fault=bool(faults),
        alarm_times_s=tuple(float(t) for t in alarms),
    )


@dataclass(frozen=True)
class Job:
    """One run: a subject over ``point``'s links, with a seed and optional overrides.

    ``fault`` False drops the scenario's radio failures (the heartbeat study's
    no-fault runs).
    """

    subject: Subject
    point: LinkPoint | None
    seed: int | None = None
    heartbeat_timeout: float | None = None
    fault: bool = True

    def scenario(self) -> Scenario:
        """The scenario this job flies."""
        sc = load_scenario(self.subject.scenario)
        changes: dict[str, Any] = {}
        if self.subject.duration is not None:
            changes["duration"] = self.subject.duration
        if self.seed is not None:
            changes["seed"] = self.seed
        if not self.fault:
            changes["radio_failures"] = ()
        if changes:
            sc = sc.replace(**changes)
        return with_links(sc, self.point, self.heartbeat_timeout)


def fly(job: Job) -> Outcome:
    """Fly ``job`` and return its outcome (the unit of work of ``map_runs``)."""
    from formflight.simulation.run import run

    try:
        result = run(job.scenario(), controller=job.subject.controller)
        return outcome_of(result, job.subject, job.point, job.heartbeat_timeout, job.fault)
    except Exception as exc:  # which of hundreds of runs it was, beside the traceback
        where = "perfect links" if job.point is None else job.point.label
        exc.add_note(
            f"links study: {job.subject.label} over {where}, seed {job.seed}, "
            f"heartbeat timeout {job.heartbeat_timeout}, fault {job.fault}"
        )
        raise


# ---------------------------------------------------------------- judging


@dataclass(frozen=True)
class Judged:
    """A run judged against its subject's perfect-links run.

    Attributes
    ----------
    outcome : Outcome
    failed : dict
        Criterion name -> whether it fails, for the criteria that apply.
    settling_ratio : float
        Settling time over the perfect-links run's (NaN if either never settles).
    drift_m : float
        Largest distance of a healthy drone's final position from its final
        position with perfect links [m].
    """

    outcome: Outcome
    failed: dict[str, bool]
    settling_ratio: float
    drift_m: float

    @property
    def letters(self) -> str:
        """The failed criteria's letters (``LETTER``), ``""`` if none fails."""
        return "".join(LETTER[c] for c, bad in self.failed.items() if bad)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON: the outcome's fields, the verdicts, ratio and drift."""
        return self.outcome.to_dict() | json_ready(
            {"failed": self.failed, "settling_ratio": self.settling_ratio, "drift_m": self.drift_m}
        )


def applies(criterion: str, baseline: Outcome) -> bool:
    """Whether ``criterion`` is judged for the subject whose perfect-links run is ``baseline``."""
    return {
        "collision": True,
        "settling": math.isfinite(baseline.settling_time_s),
        "touchdown": baseline.lands,
        "false_alarm": baseline.detects,
        "missed": baseline.has_fault,
    }[criterion]


def judge(outcome: Outcome, baseline: Outcome) -> Judged:
    """Which criteria ``outcome`` fails, judged against the perfect-links ``baseline``."""
    ratio = (
        outcome.settling_time_s / baseline.settling_time_s
        if baseline.settling_time_s > 0.0
        else math.nan
    )
    gap = np.linalg.norm(outcome.final_positions - baseline.final_positions, axis=1)
    drift = float(np.nanmax(gap)) if np.isfinite(gap).any() else math.nan
    touchdown_ok = (
        outcome.max_touchdown_speed_mps <= TOUCHDOWN_LIMIT_MPS  # False for NaN: no touchdown
        and outcome.landed == outcome.n_drones
    )
    verdict = {
        "collision": outcome.collisions > 0,
        # NaN compares False: a run that never settles fails here.
        "settling": not (ratio <= 1.0 + SETTLING_MARGIN and drift <= DRIFT_LIMIT_M),
        "touchdown": not touchdown_ok,
        "false_alarm": outcome.false_alarms > 0 or outcome.detection_delay_s < 0.0,
        "missed": outcome.has_fault and not math.isfinite(outcome.detection_delay_s),
    }
    failed = {c: verdict[c] for c in CRITERIA if applies(c, baseline)}
    return Judged(outcome, failed, float(ratio), drift)


def on_axis(point: LinkPoint | None, axis: str) -> float | None:
    """``point``'s value on ``axis`` if it lies on that line of the grid, else None.

    The lines: delay at zero loss; Bernoulli or bursty loss at zero delay (zero
    loss on both); range at zero delay and loss (no limit is ``inf``).
    """
    if point is None or point.jitter:
        return None
    if axis == "delay":
        return point.delay if point.loss == 0.0 and point.range is None else None
    if axis in ("loss", "bursty loss"):
        kind_ok = point.loss == 0.0 or point.bursty == (axis == "bursty loss")
        return point.loss if point.delay == 0.0 and point.range is None and kind_ok else None
    if axis == "range":
        if point.delay == 0.0 and point.loss == 0.0:
            return math.inf if point.range is None else point.range
        return None
    raise FormflightError(f"on_axis: axis {axis!r} is not one of {', '.join(AXES)}")


@dataclass(frozen=True)
class BreakingPoint:
    """Where one criterion first fails along one axis for one subject.

    ``value`` is the first tested value, from the benign end (delay and loss
    ascending, range descending), at which it fails; None where it holds at every
    tested value (``holds``). ``recovers``: a harsher tested value passes again.
    ``tested`` lists the values flown, benign first.
    """

    subject: str
    criterion: str
    axis: str
    value: float | None
    holds: bool
    recovers: bool
    tested: tuple[float, ...]

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON, inf (no range limit) as None."""
        d = json_ready(self)
        d["tested"] = [None if math.isinf(v) else v for v in self.tested]
        return d


def breaking_points(judged: Sequence[Judged]) -> list[BreakingPoint]:
    """For each subject, criterion and axis with a tested value: the breaking point."""
    out = []
    subjects = list(dict.fromkeys(j.outcome.subject for j in judged))
    for subject in subjects:
        mine = [j for j in judged if j.outcome.subject == subject]
        criteria = list(dict.fromkeys(c for j in mine for c in j.failed))
        for axis in AXES:
            line = [(v, j) for j in mine if (v := on_axis(j.outcome.point, axis)) is not None]
            if len({v for v, _ in line}) < 2:
                continue  # the origin alone is no axis
            line.sort(key=lambda vj: -vj[0] if axis == "range" else vj[0])
            for c in criteria:
                fails = [j.failed[c] for _, j in line]
                first = fails.index(True) if True in fails else None
                out.append(
                    BreakingPoint(
                        subject,
                        c,
                        axis,
                        None if first is None else line[first][0],
                        first is None,
                        first is not None and not all(fails[first:]),
                        tuple(v for v, _ in line),
                    )
                )
    return out


def frontier(
    judged: Sequence[Judged], subject: str, bursty: bool, criterion: str | None = None
) -> dict[float, float | None]:
    """Per tested loss, the smallest delay at which ``subject`` fails ``criterion``.

    ``criterion`` None: any criterion. None for a loss at which every delay passes.
    Zero loss belongs to both kinds.
    """
    out: dict[float, float | None] = {}
    for j in judged:
        p = j.outcome.point
        if j.outcome.subject != subject or p is None or p.range is not None or p.jitter:
            continue
        if p.loss > 0.0 and p.bursty != bursty:
            continue
        bad = any(j.failed.values()) if criterion is None else j.failed.get(criterion, False)
        out.setdefault(p.loss, None)
        if bad:
            best = out[p.loss]
            out[p.loss] = p.delay if best is None else min(best, p.delay)
    return dict(sorted(out.items()))


# ---------------------------------------------------------------- heartbeat study

HEARTBEAT_SCENARIO = "radio-failure"
HEARTBEAT_LOSSES = (0.1, 0.3)
HEARTBEAT_TIMEOUTS = (0.25, 0.5, 1.0)


@dataclass(frozen=True)
class HeartbeatPlan:
    """The heartbeat study's runs: seeds x losses x kinds x timeouts, with and without the fault."""

    seeds: tuple[int, ...] = tuple(range(10))
    losses: tuple[float, ...] = HEARTBEAT_LOSSES
    timeouts: tuple[float, ...] = HEARTBEAT_TIMEOUTS
    kinds: tuple[bool, ...] = (True, False)  # bursty, independent
    scenario: str = HEARTBEAT_SCENARIO
    controller: str = "lqr"


QUICK_HEARTBEAT = HeartbeatPlan(seeds=(0, 1), kinds=(True,))
TINY_HEARTBEAT = HeartbeatPlan(seeds=(0,), losses=(0.3,), timeouts=(0.5,), kinds=(True,))


def heartbeat_jobs(plan: HeartbeatPlan) -> list[Job]:
    """The plan's runs: its scenario's delay and jitter, the plan's loss and timeout."""
    base = load_scenario(plan.scenario).communication
    delay = 0.0 if base is None else base.delay
    jitter = 0.0 if base is None else base.jitter
    subject = Subject(plan.scenario, plan.controller)
    return [
        Job(subject, LinkPoint(delay, loss, bursty, None, jitter), seed, timeout, fault)
        for fault in (False, True)
        for bursty in plan.kinds
        for loss in plan.losses
        for timeout in plan.timeouts
        for seed in plan.seeds
    ]


@dataclass(frozen=True)
class HeartbeatRow:
    """One cell of the heartbeat study, over its seeds.

    Attributes
    ----------
    fault : bool
        The scenario's radio failure kept (True) or dropped.
    loss, bursty, timeout_s : float, bool, float
    runs : int
    false_alarms, runs_with_false_alarm : int
        Healthy drones declared failed or silent, in all runs; runs with any.
    drone_hours : float
        Healthy drones x flown time, over the runs [h].
    per_drone_hour, per_drone_hour_upper95 : float
        False alarms per drone-hour; its one-sided 95 % upper confidence bound
        (Poisson: ``chi2.ppf(0.95, 2k + 2) / 2`` alarms; 3.0 for none).
    detected, missed : int
        Runs where the fault was detected, and where it was not (fault runs only).
    delay_min_s, delay_median_s, delay_max_s : float
        Detection delay over the detected runs [s] (NaN without).
    delays_s : tuple of float
        Every detected run's detection delay [s].
    collisions : int
        Over all runs.
    delivery_ratio : float
        Mean over the runs.
    """

    fault: bool
    loss: float
    bursty: bool
    timeout_s: float
    runs: int
    false_alarms: int
    runs_with_false_alarm: int
    drone_hours: float
    per_drone_hour: float
    per_drone_hour_upper95: float
    detected: int
    missed: int
    delay_min_s: float
    delay_median_s: float
    delay_max_s: float
    delays_s: tuple[float, ...]
    collisions: int
    delivery_ratio: float

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON, NaN as None."""
        d = json_ready(self)
        d["delays_s"] = list(self.delays_s)
        return d


def poisson_upper95(k: int) -> float:
    """One-sided 95 % upper confidence bound on a Poisson mean after ``k`` events."""
    from scipy.stats import chi2

    return float(chi2.ppf(0.95, 2 * k + 2) / 2.0)


def heartbeat_summary(runs: Iterable[Outcome]) -> list[HeartbeatRow]:
    """The heartbeat study's runs grouped by (fault, kind, loss, timeout), in first-seen order."""
    groups: dict[tuple[bool, bool, float, float], list[Outcome]] = {}
    for o in runs:
        if o.point is None or o.heartbeat_timeout is None:
            continue
        key = (o.fault, o.point.bursty, o.point.loss, o.heartbeat_timeout)
        groups.setdefault(key, []).append(o)
    rows = []
    for (fault, bursty, loss, timeout), group in groups.items():
        alarms = sum(o.false_alarms for o in group)
        hours = sum(o.healthy * o.duration_s for o in group) / 3600.0
        delays = tuple(o.detection_delay_s for o in group if math.isfinite(o.detection_delay_s))
        rows.append(
            HeartbeatRow(
                fault=fault,
                loss=loss,
                bursty=bursty,
                timeout_s=timeout,
                runs=len(group),
                false_alarms=alarms,
                runs_with_false_alarm=sum(o.false_alarms > 0 for o in group),
                drone_hours=hours,
                per_drone_hour=alarms / hours,
                per_drone_hour_upper95=poisson_upper95(alarms) / hours,
                detected=len(delays) if fault else 0,
                missed=len(group) - len(delays) if fault else 0,
                delay_min_s=min(delays, default=math.nan),
                delay_median_s=statistics.median(delays) if delays else math.nan,
                delay_max_s=max(delays, default=math.nan),
                delays_s=delays,
                collisions=sum(o.collisions for o in group),
                delivery_ratio=float(np.nanmean([o.delivery_ratio for o in group])),
            )
        )
    return rows


# ---------------------------------------------------------------- the study


@dataclass(frozen=True)
class LinksStudy:
    """The sweep and the heartbeat study, flown and judged.

    Attributes
    ----------
    grid : Grid
    subjects : tuple of Subject
    baselines : list of Outcome
        Each subject with perfect links, in ``subjects``' order.
    judged : list of Judged
        Each subject at each grid point.
    breaking : list of BreakingPoint
    heartbeat : list of Outcome
        The heartbeat study's runs (empty without one).
    heartbeat_rows : list of HeartbeatRow
    environment : dict
        Versions, processor, cores, load and wall time of the study.
    """

    grid: Grid
    subjects: tuple[Subject, ...]
    baselines: list[Outcome]
    judged: list[Judged]
    breaking: list[BreakingPoint]
    heartbeat: list[Outcome]
    heartbeat_rows: list[HeartbeatRow]
    environment: dict[str, Any]

    @property
    def criteria(self) -> dict[str, str]:
        """Each criterion's name and what fails it (``CRITERIA``)."""
        return dict(CRITERIA)

    def frontiers(self) -> list[dict[str, Any]]:
        """Per subject and loss kind: per loss, the smallest failing delay (any criterion)."""
        out = []
        for s in self.subjects:
            for bursty in (False, True) if self.grid.bursty else (False,):
                f = frontier(self.judged, s.label, bursty)
                out.append(
                    {
                        "subject": s.label,
                        "bursty": bursty,
                        "losses": list(f),
                        "first_failing_delay_s": list(f.values()),
                    }
                )
        return out

    def to_dict(self) -> dict[str, Any]:
        """The whole study as plain JSON-ready data."""
        return {
            "grid": dataclasses.asdict(self.grid),
            "subjects": [dataclasses.asdict(s) | {"label": s.label} for s in self.subjects],
            "criteria": CRITERIA,
            "thresholds": {
                "settling_margin": SETTLING_MARGIN,
                "drift_limit_m": DRIFT_LIMIT_M,
                "touchdown_limit_mps": TOUCHDOWN_LIMIT_MPS,
                "burst_length_packets": BURST_LENGTH,
            },
            "baselines": [b.to_dict() for b in self.baselines],
            "results": [j.to_dict() for j in self.judged],
            "breaking_points": [b.to_dict() for b in self.breaking],
            "frontiers": self.frontiers(),
            "heartbeat": {
                "runs": [o.to_dict() for o in self.heartbeat],
                "summary": [r.to_dict() for r in self.heartbeat_rows],
            },
            "environment": self.environment,
        }


def environment() -> dict[str, Any]:
    """Versions, processor and cores of this machine, and its load now."""
    import numba
    import scipy

    from formflight._version import __version__

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            names = [ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    return {
        "formflight": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "scipy": scipy.__version__,
        "processor": cpu,
        "cores": os.cpu_count(),
        "load_average_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }


def links_study(
    grid: Grid = QUICK_GRID,
    subjects: Sequence[Subject] = SUBJECTS,
    heartbeat: HeartbeatPlan | None = QUICK_HEARTBEAT,
    processes: int | None = None,
    announce: Callable[[int, int], None] | None = None,
    scheduler: str | None = None,
) -> LinksStudy:
    """Fly the sweep (and the heartbeat study), judge every run, find the breaking points.

    Parameters
    ----------
    grid : Grid
        The link points each subject is flown at.
    subjects : sequence of Subject
    heartbeat : HeartbeatPlan, optional
        None: no heartbeat study.
    processes : int, optional
        Worker processes (``map_runs``'s default: one per core).
    scheduler : str, optional
        A dask scheduler's address to run on instead of a local cluster.
    announce : callable, optional
        ``announce(runs, processes)`` once the runs are counted, before they start.
    """
    subjects = tuple(subjects)
    for s in subjects:
        Job(s, None).scenario()  # fail early, in this process, on a bad name or duration
    env = environment()
    start = time.perf_counter()
    points = grid.points()
    sweep = [Job(s, p) for s in subjects for p in [None, *points]]
    beats = heartbeat_jobs(heartbeat) if heartbeat is not None else []
    jobs = sweep + beats
    if announce is not None:
        announce(len(jobs), min(len(jobs), processes or os.cpu_count() or 1))
    flown = map_runs(fly, [(j,) for j in jobs], processes, scheduler)
    per = len(points) + 1
    baselines, judged = [], []
    for k in range(len(subjects)):
        base, *rest = flown[k * per : (k + 1) * per]
        baselines.append(base)
        judged += [judge(o, base) for o in rest]
    beat_runs = flown[len(sweep) :]
    env |= {
        "load_average_end": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "runs": len(jobs),
        "wall_s": time.perf_counter() - start,
    }
    return LinksStudy(
        grid,
        subjects,
        baselines,
        judged,
        breaking_points(judged),
        beat_runs,
        heartbeat_summary(beat_runs),
        env,
    )
