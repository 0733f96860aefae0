"""The runs behind the thesis report's sections, as plain data for ``viz.report`` to draw.

One ``collect_*`` function per section flies its study and returns what the
section shows: the results, the study's rows, the scenario descriptions.
None of them writes a file or draws; each calls ``advance(label)`` after each
of its progress steps (``formflight.report`` counts them).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from formflight.io.scenario import builtin_names, load_scenario
from formflight.metrics import summarize
from formflight.result import SimResult
from formflight.studies import links
from formflight.studies import reconfigure_bench as rb
from formflight.studies.compare import THESIS_SMC_OVER_LQR, Run, settling_ratios

COMPARISON_SCENARIO = "hierarchical-formation"
COMPARISON_CASES = ("nominal", "mismatch", "disturbance")
CONTROLLERS = ("lqr", "smc")
LANDING_SCENARIO = "moving-platform-landing"
# The links section's heartbeat study: one seed of links-sweep --quick's.
LINKS_HEARTBEAT = links.HeartbeatPlan(seeds=(0,), kinds=(True,))
FAILURE_SCENARIOS = ("engine-failure", "leader-failure")

Advance = Callable[[str], None]


def _no_progress(label: str) -> None:
    """The default ``advance``: progress goes nowhere."""


# ---------------------------------------------------------------- (a) comparison


@dataclass(frozen=True)
class ComparisonData:
    """LQR-I vs SMC-PD (Publication II): every run's metrics and one run's arrays.

    Attributes
    ----------
    scenario, cases : str, tuple of str
        The scenario flown and its cases, each with every controller.
    runs : list of Run
        One per case and controller, in that order.
    ratios : dict
        SMC-PD / LQR-I swarm settling time per case (``settling_ratios``).
    thesis_ratio : float
        The thesis's ratio for the nominal case.
    featured : (case, controller)
        The run whose arrays are kept for its plots and animation.
    result : SimResult
        That run.
    """

    scenario: str
    cases: tuple[str, ...]
    runs: list[Run]
    ratios: dict
    thesis_ratio: float
    featured: tuple[str, str]
    result: SimResult


def comparison_cases(quick: bool) -> tuple[str, ...]:
    """The comparison's cases: the nominal one only in the short suite."""
    return COMPARISON_CASES[:1] if quick else COMPARISON_CASES


def collect_comparison(quick: bool, advance: Advance = _no_progress) -> ComparisonData:
    """Fly ``hierarchical-formation`` in each case with each controller; one step per run."""
    from formflight.simulation.run import run

    cases = comparison_cases(quick)
    featured = ("disturbance" if "disturbance" in cases else cases[0], "smc")
    runs: list[Run] = []
    kept: SimResult | None = None
    for case in cases:
        for ctrl in CONTROLLERS:
            result = run(load_scenario(COMPARISON_SCENARIO, case), controller=ctrl)
            runs.append(Run(case, ctrl, summarize(result).to_dict()))
            if (case, ctrl) == featured:  # keep one run's arrays for its plots, not all six
                kept = result
            advance(f"{COMPARISON_SCENARIO} {case} {ctrl}")
    assert kept is not None  # featured is one of the (case, controller) pairs flown
    return ComparisonData(
        COMPARISON_SCENARIO,
        cases,
        runs,
        settling_ratios(runs),
        THESIS_SMC_OVER_LQR,
        featured,
        kept,
    )


# ---------------------------------------------------------------- (b) reconfiguration


@dataclass(frozen=True)
class ReconfigurationData:
    """The multi-failure reconfiguration benchmark (Publication V), flown.

    Attributes
    ----------
    swarms : tuple of Swarm
        The benchmark's swarms.
    rows : list of BenchmarkRow
        One per swarm, failure set and method.
    findings : list of Finding
        Publication V's findings checked on ``rows`` and the TPS lambda study.
    methods : list of str
        The assignment methods, in the rows' order.
    shown : list of Instance
        The instances whose assignments are drawn: the largest planar swarm's,
        both failure sets.
    """

    swarms: tuple[rb.Swarm, ...]
    rows: list[rb.BenchmarkRow]
    findings: list[rb.Finding]
    methods: list[str]
    shown: list[rb.Instance]


def collect_reconfiguration(quick: bool, advance: Advance = _no_progress) -> ReconfigurationData:
    """Fly the benchmark, then the TPS lambda study; one step each."""
    swarms = rb.QUICK_SWARMS if quick else rb.SWARMS
    rows = rb.benchmark(swarms)
    advance("reconfiguration benchmark")
    lam_rows = rb.lambda_study(swarms)
    found = rb.findings(rows, lam_rows)
    advance("TPS lambda study")
    methods = list(dict.fromkeys(r.method for r in rows))
    instances = rb.instances(swarms)
    planar = [i for i in instances if float(np.ptp(i.positions[:, 2])) < 1e-9] or instances
    largest = max(len(i.positions) for i in planar)
    shown = [i for i in planar if len(i.positions) == largest]
    return ReconfigurationData(tuple(swarms), rows, found, methods, shown)


# ---------------------------------------------------------------- (c) landing, (d) failure


@dataclass(frozen=True)
class ScenarioRun:
    """One built-in scenario flown: its name, its description and the result."""

    name: str
    description: str
    result: SimResult


def collect_landing(advance: Advance = _no_progress) -> ScenarioRun | None:
    """Fly ``moving-platform-landing`` (Publication III); None where it is not built. One step."""
    if LANDING_SCENARIO not in builtin_names():
        advance("landing (not built)")
        return None
    flown = _fly(LANDING_SCENARIO)
    advance(LANDING_SCENARIO)
    return flown


def failure_scenarios(quick: bool) -> tuple[str, ...]:
    """The built-in failure scenarios (the first only in the short suite)."""
    present = [s for s in FAILURE_SCENARIOS if s in builtin_names()]
    return tuple(present[:1] if quick else present)


def collect_failures(quick: bool, advance: Advance = _no_progress) -> list[ScenarioRun]:
    """Fly each failure scenario (Publication IV); one step each, one if none is built."""
    names = failure_scenarios(quick)
    if not names:
        advance("engine failure (not built)")
    flown = []
    for name in names:
        flown.append(_fly(name))
        advance(name)
    return flown


def _fly(name: str) -> ScenarioRun:
    from formflight.simulation.run import run

    scenario = load_scenario(name)
    return ScenarioRun(name, scenario.description, run(scenario))


# ---------------------------------------------------------------- (e) links


def collect_links(quick: bool, advance: Advance = _no_progress) -> links.LinksStudy:
    """The links study (``studies.links``): its quick grid, and the heartbeat study on
    one seed; in the short suite ``hierarchical-formation`` with LQR-I on a 2 x 2 grid
    and one heartbeat run each with and without the fault. One step."""
    if quick:
        study = links.links_study(links.TINY_GRID, links.SUBJECTS[:1], links.TINY_HEARTBEAT)
    else:
        study = links.links_study(links.QUICK_GRID, links.SUBJECTS, LINKS_HEARTBEAT)
    advance("links study")
    return study


# ---------------------------------------------------------------- (f) the claim, read back

# The sub-folders ``make claim-study`` writes: sweeps of the tuned pair and of the literal
# LQR-I against the tuned SMC-PD, and the three tuning studies.
CLAIM_SWEEPS = {"tuned": "tuned LQR-I and SMC-PD", "literal": "literal LQR-I and tuned SMC-PD"}
CLAIM_STUDIES = {"tune-lqr": "LQR-I", "tune-smc": "SMC-PD", "tune-literal": "literal LQR-I"}


@dataclass(frozen=True)
class ClaimData:
    """A finished ``make claim-study`` folder: each sweep's rows and summary, each study's
    finished trials and importances (``studies.tune.read_studies``)."""

    folder: str
    sweeps: dict[str, tuple[list[dict], list]]  # label -> (rows, summarize_sweep)
    studies: dict[str, tuple[list[tuple[int, float, bool]], dict[str, float]]]


def collect_claim(folder: Path, advance: Advance = _no_progress) -> ClaimData:
    """Read the sweeps and tuning studies of a claim folder (nothing is flown). One step."""
    from formflight.errors import FormflightError
    from formflight.studies import sweep as sw
    from formflight.studies.sweep_summary import summarize_sweep
    from formflight.studies.tune import read_studies

    sweeps = {}
    for name, label in CLAIM_SWEEPS.items():
        if (folder / name / sw.TABLE).is_file():
            rows = sw.read_rows(folder / name)
            sweeps[label] = (rows, summarize_sweep(rows))
    studies = {}
    for name, label in CLAIM_STUDIES.items():
        journal = folder / name / "study.journal"
        if journal.is_file():
            for trials, importance in read_studies(journal).values():
                studies[label] = (trials, importance)
    if not sweeps:
        raise FormflightError(
            f"{folder}: --studies: no {', '.join(f'{n}/{sw.TABLE}' for n in CLAIM_SWEEPS)} "
            "here (make claim-study writes them)"
        )
    advance("studies")
    return ClaimData(str(folder), sweeps, studies)
