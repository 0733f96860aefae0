"""Controller tuning with optuna under one specification for every controller (docs/studies.md).

The specification (ours, the same for LQR-I and SMC-PD, as ``scripts/tune_formation.py``
had it): on the nominal case, the fastest swarm settling time such that no drone
overshoots by more than 2 %, nothing collides or crashes, and every drone settles; in
every other case of the file, no collision, no crash, and every drone ends within
0.25 m of its final setpoint.

The search space is the same shape for both: three of the controller's gains
(:data:`KNOBS`), each scaled from formflight's defaults by a factor in
[1/100, 100], log-uniform: four decades, so that a best trial at the edge of the
range says the range, not the controller, limits it. The ``grid`` sampler is the
tuning script's grid, the factors 1/3, 1 and 3 for each knob (27 points).

Trials are evaluated on a dask cluster, several at once (optuna's ask and tell), and
the study is kept in an optuna journal file, so a tuning run that stops can be run
again to go on, and the study can be read with optuna's own tools.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from formflight.errors import DivergenceError, InvalidArgumentError
from formflight.io.scenario import Scenario

MAX_OVERSHOOT_PCT = 2.0
MAX_FINAL_ERROR_M = 0.25  # in the cases other than nominal
LOW, HIGH = 0.01, 100.0  # the range of every scale factor
GRID = (1 / 3, 1.0, 3.0)  # the tuning script's factors
SAMPLERS = ("tpe", "random", "qmc", "grid")

# The three gains each controller tunes: a field of its table, and which entries scale.
KNOBS: dict[str, tuple[tuple[str, str, tuple[int, ...] | None], ...]] = {
    "lqr": (
        ("q_integral", "q_integral", None),
        ("q_velocity", "q_state", (0, 1, 2)),
        ("q_position", "q_state", (9, 10, 11)),
    ),
    "smc": (("kp", "kp", None), ("kd", "kd", None), ("k", "k", None)),
}


def tuned_controller(scenario: Scenario, controller: str, scales: dict[str, float]) -> Any:
    """The scenario's ``[controller]`` table with ``controller``'s knobs scaled.

    A knob's entries are formflight's defaults (the schema's) times its scale, not
    the file's gains, so every trial starts from the same point whatever the file
    holds; everything else (the other entries, design, integral error, limits) is
    the file's.
    """
    from formflight.io.schema import LQRSpec, SMCSpec

    if controller not in KNOBS:
        raise InvalidArgumentError(f"--controller: {controller!r} is not one of lqr, smc")
    default: Any = {"lqr": LQRSpec, "smc": SMCSpec}[controller]()
    spec = getattr(scenario.controller, controller)
    for knob, field, entries in KNOBS[controller]:
        scale = scales[knob]
        base, mine = getattr(default, field), getattr(spec, field)
        if isinstance(base, list):
            new = [
                b * scale if entries is None or i in entries else m
                for i, (b, m) in enumerate(zip(base, mine, strict=True))
            ]
        else:
            new = base * scale
        spec = spec.model_copy(update={field: new})
    return scenario.controller.model_copy(update={controller: spec, "type": controller})


@dataclass(frozen=True)
class Verdict:
    """One candidate's score: the nominal settling time, and what breaks the spec."""

    settling_time_s: float
    max_overshoot_pct: float
    violations: tuple[float, ...]  # each <= 0 where the spec holds (optuna's constraints)
    failed: str | None  # the first broken rule, for the trial's attributes

    @property
    def feasible(self) -> bool:
        return all(v <= 0 for v in self.violations)


def judge(text: str, source: str, controller: str, scales: dict[str, float]) -> Verdict:
    """Fly the nominal case of scenario ``text`` and, if it meets the spec, every other
    case; the verdict (one dask task)."""
    from formflight.io.scenario import parse_scenario
    from formflight.metrics import summarize
    from formflight.simulation.run import run

    nominal = parse_scenario(text, source)
    cases = [c for c in nominal.cases if c != nominal.case]

    def flown(case: str | None) -> Any:
        sc = parse_scenario(text, source, case)
        sc = sc.replace(controller=tuned_controller(sc, controller, scales))
        try:
            return summarize(run(sc)).swarm
        except DivergenceError:
            return None

    m = flown(None)
    if m is None:
        return Verdict(math.inf, math.inf, (1.0, 1.0, 1.0, 1.0), "nominal diverged")
    settle = m.settling_time_s if math.isfinite(m.settling_time_s) else math.inf
    rules = (
        m.max_overshoot_pct - MAX_OVERSHOOT_PCT,
        float(m.collisions + m.crashed),
        0.0 if math.isfinite(settle) else 1.0,
    )
    names = ("overshoot over 2 %", "collision or crash", "not settled")
    failed = next((n for n, v in zip(names, rules, strict=True) if v > 0), None)
    worst = 0.0
    if failed is None:  # the other cases only for a nominal flight that meets the spec
        for case in cases:
            c = flown(case)
            bad = (
                1.0
                if c is None
                else max(float(c.collisions + c.crashed), c.max_final_error_m - MAX_FINAL_ERROR_M)
            )
            worst = max(worst, bad)
            if bad > 0 and failed is None:
                failed = f"{case}: diverged, collided, crashed or ended off its slot"
    return Verdict(settle, m.max_overshoot_pct, (*rules, worst), failed)


def make_sampler(name: str, seed: int, controller: str) -> Any:
    """An optuna sampler by name; ``grid`` is the tuning script's 27 points."""
    import optuna

    constraints: Callable[[Any], Any] = lambda t: t.user_attrs["violations"]  # noqa: E731
    if name == "tpe":
        with warnings.catch_warnings():  # constraints_func is marked experimental
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return optuna.samplers.TPESampler(seed=seed, constraints_func=constraints)
    if name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    if name == "qmc":
        return optuna.samplers.QMCSampler(seed=seed, scramble=True)
    if name == "grid":  # the points are queued in the study (``_queue_grid``); none is drawn
        return optuna.samplers.RandomSampler(seed=seed)
    raise InvalidArgumentError(f"--sampler: {name!r} is not one of {', '.join(SAMPLERS)}")


def _queue_grid(study: Any, controller: str) -> int:
    """Queue the grid's points not yet tried (in the grid's order); the grid's size.

    optuna's own GridSampler stops the study from inside ``optimize``, which the
    ask-and-tell loop here does not run, so the grid is a queue of fixed trials.
    """
    knobs = [knob for knob, _, _ in KNOBS[controller]]
    from optuna.trial import TrialState

    tried = set()
    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.WAITING)):
        params = t.params or t.system_attrs.get("fixed_params", {})
        tried.add(tuple(params.get(k) for k in knobs))
    points = list(itertools.product(GRID, repeat=len(knobs)))
    for point in points:
        if point not in tried:
            study.enqueue_trial(dict(zip(knobs, point, strict=True)))
    return len(points)


def _suggest(trial: Any, controller: str) -> dict[str, float]:
    return {
        knob: trial.suggest_float(knob, LOW, HIGH, log=True) for knob, _, _ in KNOBS[controller]
    }


@dataclass
class TuneProgress:
    """Trials finished (``done``), of them feasible, and the best feasible value so far."""

    total: int
    kept_before: int
    done: int = 0
    feasible: int = 0
    best: float = math.inf


def study_name(source: str, controller: str, sampler: str, settings: Sequence[Any] = ()) -> str:
    """The study's name in its storage: one study per scenario, settings, controller and
    sampler (settings as a short hash)."""
    name = f"formflight-{Path(source).stem}-{controller}-{sampler}"
    if settings:
        pairs = json.dumps([(s.key, list(s.values)) for s in settings])
        name += "-" + hashlib.sha256(pairs.encode()).hexdigest()[:8]
    return name


def tuned_text(source: str, settings: Sequence[Any] = ()) -> str:
    """The scenario's TOML text with each ``--set`` setting (one value each) laid over it."""
    import tomli_w

    from formflight.studies.sweep import laid_over, scenario_text

    text = scenario_text(source)
    if not settings:
        return text
    for s in settings:
        if len(s.values) != 1:
            raise InvalidArgumentError(f"--set {s.key}: tuning takes one value, not a list")
    return tomli_w.dumps(laid_over(text, [(s.key, s.values[0]) for s in settings]))


def tune(
    source: str,
    controller: str,
    trials: int,
    storage: Path,
    client: Any,
    sampler: str = "tpe",
    seed: int = 0,
    on_trial: Callable[[TuneProgress], None] | None = None,
    settings: Sequence[Any] = (),
) -> Any:  # an optuna Study
    """Run the study up to ``trials`` finished trials; the optuna study.

    As many trials are in flight at once as the cluster has workers. A study found
    in ``storage`` goes on from where it stopped.
    """
    import optuna
    from distributed import as_completed

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    from formflight.io.scenario import parse_scenario

    text = tuned_text(source, settings)
    parse_scenario(text, source)  # a bad file or setting fails here, before the study
    storage.parent.mkdir(parents=True, exist_ok=True)
    from optuna.storages.journal import JournalFileBackend

    backend = JournalFileBackend(str(storage))
    study = optuna.create_study(
        study_name=study_name(source, controller, sampler, settings),
        storage=optuna.storages.JournalStorage(backend),
        sampler=make_sampler(sampler, seed, controller),
        direction="minimize",
        load_if_exists=True,
    )
    finished = (optuna.trial.TrialState.COMPLETE,)
    # Trials left running by a stopped run are failed now, and not counted: their
    # points are asked again (a grid's are queued again).
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        study.tell(t.number, state=optuna.trial.TrialState.FAIL)
    before = len(study.get_trials(deepcopy=False, states=finished))
    progress = TuneProgress(trials, before)
    if sampler == "grid":
        progress.total = min(trials, _queue_grid(study, controller))
    workers = max(len(client.scheduler_info().get("workers", {})), 1)
    running: dict[Any, Any] = {}
    pool = as_completed()

    def ask() -> None:
        trial = study.ask()
        scales = _suggest(trial, controller)
        future = client.submit(judge, text, source, controller, scales, pure=False)
        running[future] = trial
        pool.add(future)

    todo = max(progress.total - before, 0)
    for _ in range(min(workers, todo)):
        ask()
        todo -= 1
    try:
        for future in pool:
            trial = running.pop(future)
            verdict = future.result()
            trial.set_user_attr("violations", list(verdict.violations))
            trial.set_user_attr("max_overshoot_pct", verdict.max_overshoot_pct)
            trial.set_user_attr("failed", verdict.failed)
            # The value is the settling time; an infeasible trial's stays as a number
            # (inf where it never settled) and its constraints say why it is out.
            value = verdict.settling_time_s if math.isfinite(verdict.settling_time_s) else 1e6
            study.tell(trial, value)
            progress.done += 1
            if verdict.feasible:
                progress.feasible += 1
                progress.best = min(progress.best, verdict.settling_time_s)
            if on_trial:
                on_trial(progress)
            if todo > 0:
                ask()
                todo -= 1
    finally:
        for future, trial in running.items():
            future.cancel()
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
    return study


def best_feasible(study: Any) -> Any | None:
    """The finished trial of least settling time among those that meet the spec."""
    import optuna

    done = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    ok = [t for t in done if all(v <= 0 for v in t.user_attrs.get("violations", [1.0]))]
    return min(ok, key=lambda t: (t.value, t.number)) if ok else None


def write_tuned(
    source: str,
    controller: str,
    scales: dict[str, float],
    target: Path,
    settings: Sequence[Any] = (),
) -> Path:
    """The scenario file (settings laid over) with ``[controller]`` set to the tuned
    gains, cases kept."""
    import tomllib

    import tomli_w

    from formflight._atomic import atomic_path
    from formflight.io.scenario import parse_scenario

    text = tuned_text(source, settings)
    tables = tomllib.loads(text)
    table = tuned_controller(parse_scenario(text, source), controller, scales)
    tables["controller"] = table.model_dump(mode="json", exclude_none=True)
    with atomic_path(target) as tmp:
        tmp.write_text(tomli_w.dumps(tables))
    return target


def read_studies(
    storage: Path,
) -> dict[str, tuple[list[tuple[int, float, bool]], dict[str, float]]]:
    """Each study in a journal file: its finished trials ``(number, value, feasible)`` and
    optuna's parameter importances (PED-ANOVA; empty with fewer than two finished trials)."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    store = JournalStorage(JournalFileBackend(str(storage)))
    out = {}
    for name in optuna.get_all_study_names(store):
        study = optuna.load_study(study_name=name, storage=store)
        done = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
        trials = [
            (t.number, float(t.value),
             all(v <= 0 for v in t.user_attrs.get("violations", [1.0])))
            for t in done if t.value is not None
        ]  # fmt: skip
        importance: dict[str, float] = {}
        if len(done) > 1:
            with warnings.catch_warnings():  # PED-ANOVA (no sklearn needed) is "experimental"
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                evaluator = optuna.importance.PedAnovaImportanceEvaluator()
                importance = dict(
                    optuna.importance.get_param_importances(study, evaluator=evaluator)
                )
        out[name] = (trials, importance)
    return out
