"""Separation along synchronized straight-line transitions, against dense sampling."""

from __future__ import annotations

import numpy as np
import pytest

from formflight.planning.transitions import synchronized_min_separation


def _sampled(a: np.ndarray, b: np.ndarray, k: int = 20001) -> float:
    s = np.linspace(0.0, 1.0, k)[:, None, None]
    p = a[None] + s * (b - a)[None]  # (k, n, 3)
    d = np.linalg.norm(p[:, :, None] - p[:, None, :], axis=-1)
    n = a.shape[0]
    d[:, np.arange(n), np.arange(n)] = np.inf
    return float(d.min())


@pytest.mark.parametrize("seed", range(5))
def test_closed_form_equals_dense_sampling(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a = rng.uniform(-3, 3, (6, 3))
    b = rng.uniform(-3, 3, (6, 3))
    exact = synchronized_min_separation(a, b)
    assert exact == pytest.approx(_sampled(a, b), abs=1e-6)
    assert exact <= _sampled(a, b) + 1e-12  # the closed form is never above a sample


def test_crossing_paths_meet() -> None:
    a = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    b = a[::-1].copy()  # they swap places through the same point
    assert synchronized_min_separation(a, b) == pytest.approx(0.0, abs=1e-12)


def test_blocks_do_not_change_the_answer(monkeypatch: pytest.MonkeyPatch) -> None:
    import formflight.planning.transitions as tr

    rng = np.random.default_rng(9)
    a = rng.uniform(0, 60, (1100, 3))
    b = a + rng.normal(0, 0.5, a.shape)
    blocked = synchronized_min_separation(a, b)
    monkeypatch.setattr(tr, "_BLOCK", 2000)
    assert synchronized_min_separation(a, b) == blocked
