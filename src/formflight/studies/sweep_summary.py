"""What a sweep's table says per case: one controller against another, with bootstrap intervals.

For each case, the runs of the two controllers are paired by seed (the same seed draws
the same noise, plants and winds for both). The statistic is the ratio of the mean
swarm settling times over the seeds where both settle, ``mean(numerator) /
mean(denominator)``; its 95 % interval is scipy's paired bootstrap over those seeds
(BCa, 10,000 resamples, seeded). Beside it, per controller: the shares of runs that
settle, collide and crash, and the mean rotor energy and energy efficiency. The choice
of statistic and interval is ours (docs/studies.md).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from formflight.errors import InvalidArgumentError
from formflight.metrics.jsonable import json_ready

RESAMPLES = 10_000
LEVEL = 0.95


@dataclass(frozen=True)
class ControllerShares:
    """One controller's runs in one case."""

    runs: int
    settled: float  # share of runs whose swarm settled
    collided: float  # share with at least one collision
    crashed: float  # share with at least one crashed drone
    failed: int  # runs that raised (rows with an error)
    mean_settling_time_s: float  # over the runs that settled
    mean_rotor_energy_j: float
    mean_energy_efficiency: float


@dataclass(frozen=True)
class CaseSummary:
    """One case: the paired ratio with its interval, and each controller's shares."""

    case: str
    numerator: str
    denominator: str
    pairs: int  # seeds where both controllers settled
    ratio: float
    ratio_low: float
    ratio_high: float
    shares: dict[str, ControllerShares]

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON, NaN and inf as None."""
        return json_ready(dataclasses.asdict(self))


def _finite(value: Any) -> bool:
    return value is not None and isinstance(value, int | float) and math.isfinite(value)


def _shares(rows: list[dict[str, Any]]) -> ControllerShares:
    ok = [r for r in rows if r.get("error") is None]
    settle = [r["settling_time_s"] for r in ok if _finite(r.get("settling_time_s"))]
    n = len(ok)

    def share(pred: Any) -> float:
        return sum(1 for r in ok if pred(r)) / n if n else math.nan

    def mean(key: str) -> float:
        vals = [r[key] for r in ok if _finite(r.get(key))]
        return float(np.mean(vals)) if vals else math.nan

    return ControllerShares(
        runs=n,
        settled=share(lambda r: _finite(r.get("settling_time_s"))),
        collided=share(lambda r: (r.get("collisions") or 0) > 0),
        crashed=share(lambda r: (r.get("crashed") or 0) > 0),
        failed=len(rows) - n,
        mean_settling_time_s=float(np.mean(settle)) if settle else math.nan,
        mean_rotor_energy_j=mean("rotor_energy_j"),
        mean_energy_efficiency=mean("energy_efficiency_m_per_kj"),
    )


def ratio_interval(
    numerator: np.ndarray, denominator: np.ndarray, seed: int = 0
) -> tuple[float, float, float]:
    """``mean(numerator) / mean(denominator)`` and its paired bootstrap interval.

    NaN for no pairs; pairs all in one proportion give a zero-width interval at the
    ratio; where BCa is undefined (a degenerate jackknife), the percentile interval.
    """
    from scipy import stats

    a = np.asarray(numerator, dtype=float)
    b = np.asarray(denominator, dtype=float)
    if a.size == 0:
        return math.nan, math.nan, math.nan
    ratio = float(a.mean() / b.mean())
    # Every pair in the same proportion (one seed, or a case that draws nothing): every
    # resample's ratio of means is that proportion, so the interval has no width.
    if a.size < 2 or np.ptp(a / b) == 0:
        return ratio, ratio, ratio

    def interval(method: str) -> tuple[float, float]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # BCa on a degenerate jackknife: NaN, handled
            res = stats.bootstrap(
                (a, b),
                lambda x, y, axis=-1: np.mean(x, axis=axis) / np.mean(y, axis=axis),
                paired=True,
                vectorized=True,
                n_resamples=RESAMPLES,
                confidence_level=LEVEL,
                method=method,
                random_state=np.random.default_rng(seed),
            )
        return float(res.confidence_interval.low), float(res.confidence_interval.high)

    low, high = interval("BCa")
    if not (math.isfinite(low) and math.isfinite(high)):  # BCa undefined: percentile
        low, high = interval("percentile")
    return ratio, low, high


def summarize_sweep(
    rows: Sequence[dict[str, Any]], numerator: str = "smc", denominator: str = "lqr"
) -> list[CaseSummary]:
    """Per case (in the table's order), the paired ratio and each controller's shares.

    Rows are paired on (case, seed, settings): runs that differ in a setting are not
    compared with each other.
    """
    got = {r["controller"] for r in rows}
    for name in (numerator, denominator):
        if name not in got:
            raise InvalidArgumentError(f"no runs of controller {name!r} in the table")
    out = []
    for case in dict.fromkeys(r["case"] for r in rows):
        mine = [r for r in rows if r["case"] == case]
        by: dict[str, dict[tuple[Any, ...], float]] = {numerator: {}, denominator: {}}
        for r in mine:
            if r["controller"] in by and r.get("error") is None:
                if _finite(r.get("settling_time_s")):
                    by[r["controller"]][(r["seed"], r["params"])] = r["settling_time_s"]
        keys = sorted(set(by[numerator]) & set(by[denominator]), key=str)
        a = np.array([by[numerator][k] for k in keys])
        b = np.array([by[denominator][k] for k in keys])
        ratio, low, high = ratio_interval(a, b)
        shares = {
            c: _shares([r for r in mine if r["controller"] == c])
            for c in dict.fromkeys(r["controller"] for r in mine)
        }
        out.append(CaseSummary(case, numerator, denominator, len(keys), ratio, low, high, shares))
    return out
