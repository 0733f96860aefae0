"""``formflight sweep-plot``: the body of the command (reading and writing pictures only)."""

from __future__ import annotations

import sys
from pathlib import Path

from formflight.errors import FormflightError
from formflight.studies import sweep as sw


def sweep_plot(folder: Path, out_dir: Path, tune_dirs: list[Path]) -> None:
    """Settling distributions of a sweep, and the history and importances of studies."""
    from formflight.cli.tune import STUDY_FILE
    from formflight.studies.tune import read_studies
    from formflight.viz.sweeps import save_sweep_figures

    if not (folder / sw.TABLE).is_file():
        raise FormflightError(f"{folder}: no {sw.TABLE} here (run formflight sweep --out)")
    histories, importances = {}, {}
    for d in tune_dirs:
        if not (d / STUDY_FILE).is_file():
            raise FormflightError(f"{d}: --tune: no {STUDY_FILE} here (run formflight tune --out)")
        for name, (trials, importance) in read_studies(d / STUDY_FILE).items():
            label = name.removeprefix("formflight-")
            histories[label] = trials
            if importance:
                importances[label] = importance
    for path in save_sweep_figures(out_dir, sw.read_rows(folder), histories, importances):
        sys.stdout.write(f"{path}\n")
