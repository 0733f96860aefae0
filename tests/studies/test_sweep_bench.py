"""The engine bench: both engines fly the same runs, and its figures follow from its times."""

from __future__ import annotations

import math
import statistics

from formflight.studies.sweep_bench import OVERHEAD_SHARE, EngineBench, engine_bench


def test_both_engines_fly_every_run_and_each_repeat_is_timed() -> None:
    b = engine_bench("step-response", runs=3, repeats=1, workers=1)
    assert (b.runs, b.workers) == (3, 1)
    assert len(b.pool_s) == len(b.dask_s) == len(b.cluster_start_s) == 1
    assert all(0 < s < d for s, d in zip(b.cluster_start_s, b.dask_s, strict=True))
    assert b.task_overhead_s > 0 and b.run_s > 0


def test_the_derived_figures_are_the_medians_arithmetic() -> None:
    b = EngineBench(200, 2, [100.0, 110.0, 90.0], [120.0, 100.0, 130.0], [3.0, 3.0, 3.0],
                    task_overhead_s=0.02, run_s=1.5)  # fmt: skip
    assert b.ratio == statistics.median([120, 100, 130]) / statistics.median([100, 110, 90])
    assert b.overhead_per_run_s == (120.0 - 100.0) / 200
    assert b.batch_for_share == math.ceil(0.02 / (OVERHEAD_SHARE * 1.5))
