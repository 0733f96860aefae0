"""The thesis suite as one offline HTML report: ``build_report(out_dir)``.

The report is a list of sections (:data:`SECTIONS`). Each section is a
:class:`SectionSpec`: a title, how many progress steps it takes, and a
``build`` function that gets a :class:`~formflight.viz.report.ReportContext`
and returns a :class:`~formflight.viz.report.Section`. The built-in sections
collect their study's data (``formflight.studies.report``), then draw it
(``formflight.viz.report``); a new study plugs in by appending one spec.
The report is built in a hidden folder inside ``out_dir`` and moved into place
only when whole: a failed or interrupted build leaves the previous report as it was.

This module sits above ``studies`` and ``viz`` (docs/testing.md): it is the
one place where the suite's runs meet its pictures.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from formflight._atomic import discard, replace_together, temporary_name
from formflight.studies import report as studies
from formflight.studies.report import (
    COMPARISON_CASES,
    COMPARISON_SCENARIO,
    CONTROLLERS,
    FAILURE_SCENARIOS,
    LANDING_SCENARIO,
)
from formflight.viz import report as draw
from formflight.viz.report import ReportContext, Section

__all__ = [
    "COMPARISON_CASES",
    "COMPARISON_SCENARIO",
    "CONTROLLERS",
    "FAILURE_SCENARIOS",
    "LANDING_SCENARIO",
    "SECTIONS",
    "ReportContext",
    "Section",
    "SectionSpec",
    "build_report",
    "claim_section",
    "comparison_section",
    "failure_section",
    "landing_section",
    "links_section",
    "reconfiguration_section",
    "staged_folder",
]


@dataclass(frozen=True)
class SectionSpec:
    """A section of the report: ``steps(quick)`` progress ticks, then ``build(ctx)``."""

    anchor: str
    title: str
    steps: Callable[[bool], int]
    build: Callable[[ReportContext], Section]


def comparison_section(ctx: ReportContext) -> Section:
    """LQR-I vs SMC-PD over the cases of ``hierarchical-formation`` (Publication II)."""
    return draw.draw_comparison(ctx, studies.collect_comparison(ctx.quick, ctx.advance))


def landing_section(ctx: ReportContext) -> Section:
    """Soft landing on a moving platform (Publication III), or a hook until it is built."""
    return draw.draw_landing(ctx, studies.collect_landing(ctx.advance), LANDING_SCENARIO)


def failure_section(ctx: ReportContext) -> Section:
    """Engine failure in the hierarchy (Publication IV): detection and bottom-up reformation."""
    flown = studies.collect_failures(ctx.quick, ctx.advance)
    return draw.draw_failures(ctx, flown, FAILURE_SCENARIOS[0])


def reconfiguration_section(ctx: ReportContext) -> Section:
    """The multi-failure reconfiguration benchmark (Publication V), flown."""
    return draw.draw_reconfiguration(ctx, studies.collect_reconfiguration(ctx.quick, ctx.advance))


def links_section(ctx: ReportContext) -> Section:
    """Where it breaks: the scenarios over delayed, lossy, short-range links; heartbeats."""
    return draw.draw_links(ctx, studies.collect_links(ctx.quick, ctx.advance))


def claim_section(folder: Path) -> SectionSpec:
    """The studies section: the SMC/LQR claim read from a finished ``make claim-study``
    folder (nothing is flown; ``build_report(studies=...)``, ``formflight report
    --studies``)."""

    def build(ctx: ReportContext) -> Section:
        return draw.draw_claim(ctx, studies.collect_claim(folder, ctx.advance))

    return SectionSpec("claim", "Studies: the SMC/LQR claim", lambda quick: 1, build)


def _failure_steps(quick: bool) -> int:
    # A run per scenario, and one animation; one step if none exists yet.
    names = studies.failure_scenarios(quick)
    return len(names) + 1 if names else 1


SECTIONS: list[SectionSpec] = [
    SectionSpec(
        "comparison",
        "Controller comparison",
        # A run per case and controller, then the plots and the animation.
        lambda quick: len(studies.comparison_cases(quick)) * len(CONTROLLERS) + 2,
        comparison_section,
    ),
    SectionSpec("landing", "Moving-platform landing", lambda quick: 1, landing_section),
    SectionSpec("failure", "Engine failure", _failure_steps, failure_section),
    # The benchmark, the lambda study, the plots.
    SectionSpec("reconfiguration", "Reconfiguration", lambda quick: 3, reconfiguration_section),
    # The study's runs, the plots.
    SectionSpec("links", "Where it breaks", lambda quick: 2, links_section),
]


def build_report(
    out_dir: str | Path,
    quick: bool = False,
    progress: Callable[[str, int, int], None] | None = None,
    sections: Sequence[SectionSpec] | None = None,
    studies_dir: str | Path | None = None,
) -> Path:
    """Run the suite and write ``out_dir/index.html``; returns its path.

    Parameters
    ----------
    out_dir : path
        The report folder, created; the pictures go in sub-folders of it.
    quick : bool
        The short suite (fewer cases, smaller swarms, fewer frames), for tests.
    progress : callable, optional
        ``progress(label, done, total)`` after each step.
    sections : sequence of SectionSpec, optional
        Default :data:`SECTIONS`.
    studies_dir : path, optional
        A finished ``make claim-study`` folder: adds the studies section
        (:func:`claim_section`) after the others.
    """
    out = Path(out_dir)
    specs = list(SECTIONS if sections is None else sections)
    if studies_dir is not None:
        specs.append(claim_section(Path(studies_dir)))
    total = sum(s.steps(quick) for s in specs) + 1
    done = 0

    def advance(label: str) -> None:
        nonlocal done
        done = min(done + 1, total - 1)
        if progress is not None:
            progress(label, done, total)

    with staged_folder(out) as stage:
        ctx = ReportContext(stage, quick, advance)
        start = time.perf_counter()
        built = [spec.build(ctx) for spec in specs]
        page = draw.page(built, quick, time.perf_counter() - start)
        (stage / "index.html").write_text(page, encoding="utf-8")
    if progress is not None:
        progress("index.html", total, total)
    return out / "index.html"


@contextlib.contextmanager
def staged_folder(out: str | Path) -> Iterator[Path]:
    """A hidden folder inside ``out`` to write into, moved into ``out`` when the block succeeds.

    Its files and folders replace their namesakes in ``out`` (a folder as a
    whole) once the block has finished; if the block raises, or is interrupted,
    they are removed and ``out`` is as it was (an ``out`` created for the block
    is removed again). ``index.html`` moves last.
    """
    out = Path(out)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    stage = temporary_name(out / "staged", "part")
    complete = False
    try:
        stage.mkdir()
        yield stage
        # All or nothing: a stop waits for these renames.
        entries = sorted(stage.iterdir(), key=lambda p: p.name == "index.html")
        replace_together([(entry, out / entry.name) for entry in entries])
        complete = True
    finally:
        discard(stage)
        if created and not complete and not any(out.iterdir()):
            out.rmdir()
