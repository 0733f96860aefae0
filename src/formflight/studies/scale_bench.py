"""Assignment at scale: wall and CPU time of ``assign`` on large random instances.

The targets (ours): ``distance`` and ``time`` under 1 s at n = 1,000 and
under 10 s at n = 5,000; ``tps`` under 2 s at n = 1,000. Instances are ours:
n drones and m = n slots drawn independently and uniformly from a cube whose
side grows with n so that the mean spacing stays about 2 m (side
``2 n^(1/3)`` m), in 3D (z varies, so ``tps`` matches in 3D) or 2D (x, y), from
a seeded ``numpy.random.Generator``. Each case is timed ``repeats`` times on
the same instance and the median reported; a first, small ``tps`` call (which
compiles the Sinkhorn kernels or loads them from numba's cache) is timed apart.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from formflight.planning.assignment import assign, assignment_costs

SIZES = (1_000, 5_000)
SCALE_METHODS = ("distance", "time", "tps")
# The targets of the module docstring: (method, n) -> seconds.
TARGETS_S = {
    ("distance", 1_000): 1.0,
    ("distance", 5_000): 10.0,
    ("time", 1_000): 1.0,
    ("time", 5_000): 10.0,
    ("tps", 1_000): 2.0,
}


@dataclass(frozen=True)
class ScaleResult:
    """Timing of one method on one instance size."""

    method: str
    n: int
    dims: int
    repeats: int
    median_wall_s: float
    median_cpu_s: float
    runs_wall_s: tuple[float, ...]
    total_distance_m: float
    max_distance_m: float
    target_s: float | None
    meets_target: bool | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        return asdict(self) | {"runs_wall_s": list(self.runs_wall_s)}


def instance(n: int, dims: int = 3, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Drones and slots, both (n, 3) [m], uniform in a cube of side 2 n^(1/3) m; z = 0 in 2D."""
    rng = np.random.default_rng(seed)
    side = 2.0 * n ** (1.0 / 3.0)
    positions = rng.uniform(0.0, side, (n, 3))
    slots = rng.uniform(0.0, side, (n, 3))
    if dims == 2:
        positions[:, 2] = 0.0
        slots[:, 2] = 0.0
    return positions, slots


def warm_up() -> float:
    """Wall time [s] of a first small ``tps`` call: compilation or loading the numba cache."""
    p, s = instance(30, 3, seed=1)
    t0 = time.perf_counter()
    assign(p, s, "tps")
    p2, s2 = instance(30, 2, seed=1)
    assign(p2, s2, "tps")
    return time.perf_counter() - t0


def time_method(method: str, n: int, dims: int = 3, repeats: int = 3, seed: int = 0) -> ScaleResult:
    """Median wall and CPU time of ``assign(..., method)`` over ``repeats`` runs."""
    positions, slots = instance(n, dims, seed)
    walls, cpus = [], []
    result = np.empty(0, dtype=int)
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        result = assign(positions, slots, method)  # type: ignore[arg-type]  # from SCALE_METHODS
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    costs = assignment_costs(positions, slots, result)
    target = TARGETS_S.get((method, n))
    median = statistics.median(walls)
    return ScaleResult(
        method=method,
        n=n,
        dims=dims,
        repeats=repeats,
        median_wall_s=median,
        median_cpu_s=statistics.median(cpus),
        runs_wall_s=tuple(walls),
        total_distance_m=costs.total_distance,
        max_distance_m=costs.max_distance,
        target_s=target,
        meets_target=None if target is None else median < target,
    )
