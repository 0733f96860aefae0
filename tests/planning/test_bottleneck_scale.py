"""The bottleneck ("time") assignment at centimetre scale equals brute force.

Found by ``make mutants``: every other brute-force check uses distances of
metres, so the tie-break's penalty for edges above the bottleneck
(``n * threshold + 1.0 + dist``) could lose its ``+ 1.0`` margin unseen;
with legs under a metre the penalty then undercuts a feasible assignment.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from formflight.planning.assignment import assign, assignment_costs


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("n,m", [(4, 4), (5, 5), (3, 5)])
def test_least_maximum_then_least_total_at_centimetre_scale(n: int, m: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    p, s = rng.uniform(-0.05, 0.05, (n, 3)), rng.uniform(-0.05, 0.05, (m, 3))
    # Oracle: every injective assignment enumerated.
    dist = np.linalg.norm(p[:, None, :] - s[None, :, :], axis=2)
    perms = np.array(list(itertools.permutations(range(m), n)))
    legs = dist[np.arange(n), perms]
    maxima, totals = legs.max(axis=1), legs.sum(axis=1)
    at_bottleneck = np.isclose(maxima, maxima.min(), rtol=1e-12, atol=1e-15)

    cost = assignment_costs(p, s, assign(p, s, "time"))
    assert cost.max_distance == pytest.approx(maxima.min(), rel=1e-12, abs=1e-15)
    assert cost.total_distance == pytest.approx(totals[at_bottleneck].min(), rel=1e-12, abs=1e-15)
