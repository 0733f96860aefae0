"""The deck's motion against its formula, compiled and not."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formflight.dynamics.deck import Deck, deck_state, surface_height

DECK = Deck(
    position=(1.0, -2.0, 0.5),
    velocity=(1.2, -0.3),
    heave_amplitude=0.15,
    heave_frequency=0.3,
    heave_phase=0.4,
    sway_amplitude=0.1,
    sway_frequency=0.2,
    sway_phase=-1.0,
    length=6.0,
    width=4.0,
)


def test_state_is_the_formula() -> None:
    t = np.linspace(0.0, 20.0, 201)
    s = DECK.state(t)
    np.testing.assert_allclose(s[:, 0], 1.0 + 1.2 * t)
    np.testing.assert_allclose(s[:, 1], -2.0 - 0.3 * t + 0.1 * np.sin(2 * math.pi * 0.2 * t - 1.0))
    np.testing.assert_allclose(s[:, 2], 0.5 + 0.15 * np.sin(2 * math.pi * 0.3 * t + 0.4))
    # The velocities are the positions' derivatives (central differences).
    h = 1e-6
    fd = (DECK.state(t + h)[:, :3] - DECK.state(t - h)[:, :3]) / (2 * h)
    np.testing.assert_allclose(s[:, 3:], fd, atol=1e-7)


def test_compiled_state_equals_python_state() -> None:
    row = DECK.packed()
    out = np.empty(6)
    for t in np.random.default_rng(0).uniform(0.0, 60.0, 50):
        deck_state(row, t, out)
        np.testing.assert_allclose(out, DECK.state(t), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize(
    ("dx", "dy", "over"),
    [(0.0, 0.0, True), (2.9, 1.9, True), (3.1, 0.0, False), (0.0, -2.1, False)],
)
def test_surface_is_the_deck_over_its_footprint_else_the_ground(
    dx: float, dy: float, over: bool
) -> None:
    t = 3.7
    c = DECK.state(t)
    centre = np.empty(6)
    z, on = surface_height(DECK.packed(), -1.0, t, c[0] + dx, c[1] + dy, centre)
    assert on == over == bool(DECK.covers(t, np.array([c[0] + dx, c[1] + dy])))
    assert z == pytest.approx(c[2] if over else -1.0)
