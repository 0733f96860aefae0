"""``formflight reconfigure-scale``: the body of the command (parsing and printing only)."""

from __future__ import annotations

import json
import sys

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from formflight.cli.common import number_list
from formflight.errors import FormflightError
from formflight.studies import scale_bench as sb


def reconfigure_scale(
    out: Console,
    err: Console,
    as_json: bool,
    sizes: str,
    methods: str,
    dims: int,
    repeats: int,
    seed: int,
) -> None:
    """Time each method at each size; print the medians against their time targets."""
    ns = number_list("--sizes", sizes, int, 1)
    chosen = [m.strip() for m in methods.split(",") if m.strip()]
    bad = [m for m in chosen if m not in sb.SCALE_METHODS]
    if bad or not chosen:
        raise FormflightError(
            f"--methods: {methods!r} is not a list of {', '.join(sb.SCALE_METHODS)}"
        )
    if dims not in (2, 3):
        raise FormflightError(f"--dims: must be 2 or 3, got {dims}")
    first = sb.warm_up()
    results = []
    for n in ns:
        for method in chosen:
            if not as_json:
                err.print(f"reconfigure-scale: {method}, n = {n} ...", markup=False)
            results.append(sb.time_method(method, n, dims, repeats, seed))
    if as_json:
        payload = {
            "first_tps_call_s": first,
            "dims": dims,
            "seed": seed,
            "results": [r.to_dict() for r in results],
        }
        sys.stdout.write(json.dumps(payload) + "\n")
        return
    table = Table(
        title=f"assignment at scale ({dims}D, m = n, seed {seed}; first tps call {first:.2f} s)"
    )
    for col in (
        "method",
        "n",
        "median wall [s]",
        "median cpu [s]",
        "target [s]",
        "met",
        "total [m]",
        "max [m]",
    ):
        table.add_column(escape(col), justify="right")
    for r in results:
        table.add_row(
            r.method,
            str(r.n),
            f"{r.median_wall_s:.3f}",
            f"{r.median_cpu_s:.3f}",
            "-" if r.target_s is None else f"{r.target_s:g}",
            "-" if r.meets_target is None else ("yes" if r.meets_target else "NO"),
            f"{r.total_distance_m:.0f}",
            f"{r.max_distance_m:.2f}",
        )
    out.print(table)
