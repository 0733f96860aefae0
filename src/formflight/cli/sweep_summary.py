"""``formflight sweep-summary``: the body of the command (reading and printing only)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rich import box
from rich.console import Console
from rich.table import Table

from formflight.cli.common import fmt
from formflight.errors import FormflightError
from formflight.studies import sweep as sw
from formflight.studies.sweep_summary import LEVEL, summarize_sweep


def sweep_summary(
    out: Console, folder: Path, numerator: str, denominator: str, as_json: bool
) -> None:
    """Read ``folder``'s table, print per case the ratio with its interval and the shares."""
    if not (folder / sw.TABLE).is_file():
        raise FormflightError(f"{folder}: no {sw.TABLE} here (run formflight sweep --out)")
    rows = sw.read_rows(folder)
    cases = summarize_sweep(rows, numerator, denominator)
    if as_json:
        sys.stdout.write(json.dumps({"cases": [c.to_dict() for c in cases]}) + "\n")
        return
    ratio = Table(
        title=f"{numerator} / {denominator}: mean swarm settling time, paired by seed "
        f"({LEVEL:.0%} bootstrap interval)",
        box=box.SIMPLE_HEAD,
    )
    for col in ("case", "pairs", "ratio", "low", "high"):
        ratio.add_column(col, justify="right")
    for c in cases:
        ratio.add_row(c.case, str(c.pairs), fmt(c.ratio), fmt(c.ratio_low), fmt(c.ratio_high))
    out.print(ratio)
    shares = Table(title="each controller's runs", box=box.SIMPLE_HEAD)
    for col in ("case", "controller", "runs", "settled", "collided", "crashed", "failed",
                "settling [s]", "rotor [J]", "eff [m/kJ]"):  # fmt: skip
        shares.add_column(col, justify="right")
    for c in cases:
        for name, s in c.shares.items():
            shares.add_row(
                c.case, name, str(s.runs), f"{s.settled:.0%}", f"{s.collided:.0%}",
                f"{s.crashed:.0%}", str(s.failed), fmt(s.mean_settling_time_s),
                fmt(s.mean_rotor_energy_j), fmt(s.mean_energy_efficiency),
            )  # fmt: skip
    out.print(shares)
