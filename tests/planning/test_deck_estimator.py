"""The deck estimator recovers a deck's motion from its measured centre."""

from __future__ import annotations

import numpy as np
import pytest

from formflight.dynamics.deck import Deck
from formflight.planning.deck_estimator import DeckEstimator

DECK = Deck(
    position=(5.0, -1.0, 0.5),
    velocity=(1.2, 0.3),
    heave_amplitude=0.15,
    heave_frequency=0.3,
    heave_phase=0.7,
    sway_amplitude=0.1,
    sway_frequency=0.1,
    sway_phase=-0.4,
)


def _estimate(deck: Deck, seconds: float) -> Deck:
    est = DeckEstimator(deck.length, deck.width)
    for t in np.arange(0.0, seconds, 0.05):  # one sample a planner tick
        est.update(t, deck.state(t)[:3])
    return est.model()


def test_the_fitted_motion_is_the_decks_once_its_slowest_cycle_is_half_seen() -> None:
    fit = _estimate(DECK, 8.0)
    assert fit.velocity == pytest.approx(DECK.velocity, abs=1e-6)
    for name in ("heave_amplitude", "heave_frequency", "sway_amplitude", "sway_frequency"):
        assert getattr(fit, name) == pytest.approx(getattr(DECK, name), rel=1e-5)
    # Phases agree modulo 2 pi: compare the predicted motion over the next seconds.
    ahead = np.arange(8.0, 12.0, 0.05)
    np.testing.assert_allclose(fit.state(ahead), DECK.state(ahead), atol=1e-5)


def test_a_deck_without_oscillation_is_fitted_without_one() -> None:
    still = Deck(position=(0.0, 0.0, 0.4), velocity=(2.0, 0.0), heave_amplitude=0.0)
    fit = _estimate(still, 5.0)
    assert fit.heave_amplitude == 0.0 and fit.sway_amplitude == 0.0
    np.testing.assert_allclose(fit.state(7.0), still.state(7.0), atol=1e-9)


def test_before_there_is_a_record_it_holds_the_last_measurement() -> None:
    est = DeckEstimator(6.0, 4.0)
    est.update(0.0, np.array([1.0, 2.0, 0.5]))
    np.testing.assert_allclose(est.model().state(3.0)[:3], [1.0, 2.0, 0.5])
