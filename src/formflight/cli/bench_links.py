"""``formflight bench --communication lossy``: a formation over perfect and lossy links."""

from __future__ import annotations

import json
import sys

from rich.console import Console
from rich.markup import escape
from rich.table import Table


def bench_links_command(
    out: Console,
    err: Console,
    as_json: bool,
    sizes: list[int],
    repeats: int,
    controller: str,
    threads: int,
) -> None:
    """Fly ``studies.bench.bench_links`` at each size; print a table or one JSON object."""
    from formflight.studies.bench import LOSSY_LINKS, bench_links, compile_time

    first = compile_time(controller)
    results = []
    for n in sizes:
        if not as_json:
            err.print(f"bench: {n} drones in formation, perfect and lossy links ...", markup=False)
        results.append(bench_links(n, repeats, controller))
    if as_json:
        rows = [
            {
                "n_drones": r.perfect.n_drones,
                "ratio": r.ratio,
                **{
                    name: part.__dict__ | {"runs_wall_s": list(part.runs_wall_s)}
                    for name, part in (("perfect", r.perfect), ("lossy", r.lossy))
                },
            }
            for r in results
        ]
        payload = {
            "compile_or_cache_load_s": first,
            "controller": controller,
            "threads": threads,
            "communication": "lossy",
            "links": LOSSY_LINKS,
            "results": rows,
        }
        sys.stdout.write(json.dumps(payload) + "\n")
        return
    table = Table(
        title=f"formflight bench --communication lossy ({controller}, {threads} threads; "
        f"first run {first:.2f} s)"
    )
    columns = ("drones", "perfect [steps/s]", "lossy [steps/s]", "ratio", "sim time [s]",
               "median wall perfect [s]", "median wall lossy [s]", "runs")  # fmt: skip
    for col in columns:
        table.add_column(escape(col), justify="right")
    for r in results:
        table.add_row(
            str(r.perfect.n_drones),
            f"{r.perfect.drone_steps_per_s:.3g}",
            f"{r.lossy.drone_steps_per_s:.3g}",
            f"{r.ratio:.2f}",
            f"{r.perfect.duration_s:g}",
            f"{r.perfect.median_wall_s:.3f}",
            f"{r.lossy.median_wall_s:.3f}",
            str(r.perfect.repeats),
        )
    out.print(table)
