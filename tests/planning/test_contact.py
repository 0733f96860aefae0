"""Drones that act on old news: extrapolate, hold, leave; silent drones detected by heartbeats.

The expectations are the contact rules of docs/communication.md written out by hand
for a two- or three-drone tree, ticked with a radio whose packets we control.
"""

from __future__ import annotations

import numpy as np
import pytest

from formflight.dynamics import layout as L
from formflight.planning.base import Inbox
from formflight.planning.detection import DetectorSettings, FailureDetector
from formflight.planning.hierarchy import DETACHED, HierarchyPlanner, tree_from_ids
from formflight.planning.radio import OUT, ContactRules, LinkParams, LinkSettings, Radio
from formflight.planning.recovery import RADIO_LOST, SLOT_MOVE, RecoveringPlanner

DT = 0.05
RULES = ContactRules(
    extrapolate_for=0.2, hold_after=0.5, land_after=1.0, land_speed=0.4, heartbeat_timeout=0.3
)


class Fixed:
    """A leader planner that returns the same rows every tick."""

    def __init__(self, rows: np.ndarray) -> None:
        self.rows = rows

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        return self.rows


def _radio(n: int, send_fails: dict[int, float] | None = None) -> Radio:
    """Lossless, undelayed links (not flagged perfect), each drone sending every tick."""
    fails = np.full(n, np.inf)
    for drone, time in (send_fails or {}).items():
        fails[drone] = time

    def resolve(sender: np.ndarray, receiver: np.ndarray) -> LinkParams:
        return LinkParams.perfect(sender.size)

    settings = LinkSettings(np.full(n, DT), np.zeros(n), resolve, send_fails=fails)
    return Radio(n, settings, DT)


def _state(pos: np.ndarray, vel_world: np.ndarray | None = None) -> np.ndarray:
    x = np.zeros((pos.shape[0], L.N_STATE))
    x[:, L.POS] = pos
    if vel_world is not None:
        # Level attitude and yaw 0: eq. (5)'s rotation is diag(1, 1, -1) (body z down).
        x[:, L.VX] = vel_world[:, 0]
        x[:, L.VY] = vel_world[:, 1]
        x[:, L.VZ] = -vel_world[:, 2]
    return x


def _pair() -> tuple[HierarchyPlanner, np.ndarray]:
    tree = tree_from_ids(["L", "F"], [None, "L"], [None, [-1.0, 0.0, 0.0]], ["tight"] * 2)
    sp0 = np.array([[0.0, 0.0, 3.0, 0.0], [-1.0, 0.0, 3.0, 0.0]])
    planner = HierarchyPlanner(tree, Fixed(sp0.copy()), sp0, DT, 100.0, 0.5, RULES)
    return planner, sp0


def test_a_follower_extrapolates_then_holds_then_leaves_and_lands() -> None:
    planner, sp0 = _pair()
    radio = _radio(2, send_fails={0: 0.5})  # the leader's last packet is sent at 0.45 s
    velocity = np.array([[1.0, 0.5, 0.0], [0.0, 0.0, 0.0]])
    leader_at = np.array([0.3, 0.1, 3.0])
    pos = np.array([leader_at, [-1.0, 0.0, 3.0]])
    seen: dict[float, np.ndarray] = {}
    for k in range(60):
        t = round(k * DT, 10)
        state = _state(pos, velocity)
        radio.begin_tick(t, state, np.zeros((2, 4)))
        sp = planner.setpoints(Inbox(t, state, radio=radio))
        seen[t] = sp[1].copy()
        pos[1] = sp[1, :3]  # the follower flies its setpoint exactly
    last = 0.45
    # Fresh: the leader's measured position plus the offset.
    np.testing.assert_allclose(seen[0.45][:3], leader_at + [-1.0, 0.0, 0.0])
    # Up to extrapolate_for old: moved on at the leader's last world velocity.
    for t in (0.5, 0.6, 0.65):
        want = leader_at + velocity[0] * (t - last) + [-1.0, 0.0, 0.0]
        np.testing.assert_allclose(seen[t][:3], want, atol=1e-12)
    # Older: hold the setpoint it had.
    for t in (0.7, 0.9, 1.45):
        np.testing.assert_array_equal(seen[t], seen[0.65])
    # Nothing for land_after (1.0 s after 0.45 s): out at the first tick past 1.45 s,
    # hovering hold_after (0.5 s) more, then down at land_speed per tick.
    assert planner.status[1] == OUT
    np.testing.assert_array_equal(seen[1.5], seen[0.65])
    np.testing.assert_array_equal(seen[1.95], seen[0.65])
    for k, t in enumerate((2.0, 2.05, 2.1)):
        np.testing.assert_allclose(seen[t][2], seen[0.65][2] - 0.4 * DT * (k + 1), atol=1e-12)
    np.testing.assert_allclose(seen[2.1][:2], seen[0.65][:2])


def test_a_silent_drone_is_declared_after_the_heartbeat_timeout_and_bypassed() -> None:
    # L - S - F: S goes silent; F moves up into S's slot.
    ids = ["L", "S", "F"]
    tree = tree_from_ids(ids, [None, "L", "S"], [None, [-1.0, 0, 0], [-1.0, 0, 0]], ["tight"] * 3)
    sp0 = np.array([[0.0, 0, 3, 0], [-1.0, 0, 3, 0], [-2.0, 0, 3, 0]])
    hierarchy = HierarchyPlanner(tree, Fixed(sp0.copy()), sp0, DT, 1.0, 0.5, RULES)
    planner = RecoveringPlanner(hierarchy, FailureDetector(DetectorSettings(), 3), tuple(ids))
    radio = _radio(3, send_fails={1: 1.0})  # S's last packet: 0.95 s
    pos = sp0[:, :3].copy()
    for k in range(40):
        t = round(k * DT, 10)
        state = _state(pos)
        radio.begin_tick(t, state, np.zeros((3, 4)))
        planner.setpoints(Inbox(t, state, radio=radio))
    lost = [e for e in planner.events if e.kind == RADIO_LOST]
    assert len(lost) == 1 and lost[0].drone == 1
    # Declared at the first tick more than 0.3 s after the last packet (0.95 s): 1.3 s.
    assert lost[0].time == pytest.approx(1.3)
    assert "last heard at 0.950 s" in lost[0].detail
    moves = [e for e in planner.events if e.kind == SLOT_MOVE]
    assert [m.drone for m in moves] == [2]
    assert hierarchy.tree.parent.tolist() == [-1, DETACHED, 0]


def test_nothing_heard_is_not_a_failure_while_the_drone_still_talks() -> None:
    ids = ["L", "S", "F"]
    tree = tree_from_ids(ids, [None, "L", "S"], [None, [-1.0, 0, 0], [-1.0, 0, 0]], ["tight"] * 3)
    sp0 = np.array([[0.0, 0, 3, 0], [-1.0, 0, 3, 0], [-2.0, 0, 3, 0]])
    hierarchy = HierarchyPlanner(tree, Fixed(sp0.copy()), sp0, DT, 1.0, 0.5, RULES)
    planner = RecoveringPlanner(hierarchy, FailureDetector(DetectorSettings(), 3), tuple(ids))
    radio = _radio(3)
    for k in range(40):
        t = round(k * DT, 10)
        state = _state(sp0[:, :3])
        radio.begin_tick(t, state, sp0)
        planner.setpoints(Inbox(t, state, radio=radio))
    assert planner.events == []
    assert hierarchy.tree.active.all()
