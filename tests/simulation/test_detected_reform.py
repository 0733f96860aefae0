"""Publication V's reconfiguration with the failures in the loop (``studies.detected_reform``).

The expectations come from outside the planner: the t = 0 study's assignment of the
same problem, the plan's own straight lines, the detector's latency, the heartbeat
timeout counted on the planner's ticks, and the contact rules written out.
"""

from __future__ import annotations

import numpy as np
import pytest

from formflight.planning.assignment import assign
from formflight.planning.leaderless_reform import REFORM_PLAN
from formflight.planning.radio import ContactRules
from formflight.planning.recovery import FAILURE_DETECTED, RADIO_LOST
from formflight.studies import detected_reform as dr
from formflight.studies import reconfigure_bench as rb
from formflight.studies.reconfiguration import HOLD

DT = 0.05  # the planner period of the study's scenarios [s]
GRID = rb.Swarm("grid-3x3", "grid", 9)


@pytest.fixture(scope="module")
def instance() -> rb.Instance:
    return rb.instances((GRID,), seed=0)[0]  # clustered: s4 and s7


def _ticks(result, t0: float) -> np.ndarray:
    """Log rows at planner ticks from ``t0`` on (a setpoint is held over its tick)."""
    k = np.rint(result.time / DT)
    return np.flatnonzero((np.abs(result.time - k * DT) < 1e-9) & (result.time >= t0 - 1e-9))


def test_an_engine_failure_is_detected_and_every_survivor_flies_the_told_plan(
    instance: rb.Instance,
) -> None:
    flight = dr.fly_detected(instance, "grid", rb.SPACING, "distance", "engine", "perfect")
    p, result, row = flight.planner, flight.result, flight.row
    alive = np.setdiff1d(np.arange(9), instance.failed)
    # Every survivor declared both failed drones at one tick, no sooner than the
    # detector's confirmation time after the fault and before they reach the ground
    # (free fall from 6 m takes 1.1 s).
    seen = p.declared_at[np.ix_(alive, instance.failed)]
    assert np.unique(seen).size == 1
    delay = seen[0, 0] - dr.FAIL_AT
    assert 0.2 - 1e-9 <= delay < 1.1
    assert not np.isfinite(p.declared_at[np.ix_(alive, alive)]).any()
    kinds = [(e.kind, e.drone) for e in result.events if e.kind == FAILURE_DETECTED]
    assert sorted(kinds) == [(FAILURE_DETECTED, int(j)) for j in instance.failed]
    # One plan, committed HOLD after the declaration, for exactly the failed drones; its
    # slots are those the t = 0 study assigns the same survivors.
    plan = p.plans[int(p.plan_of[alive[0]])]
    assert np.all(p.plan_of[alive] == p.plan_of[alive[0]])
    assert plan.committed_at == pytest.approx(seen[0, 0] + HOLD, abs=1e-9)
    np.testing.assert_array_equal(plan.survivors, alive)
    told = instance.slots[assign(instance.survivors, instance.slots, "distance")]
    np.testing.assert_array_equal(plan.transition.goals, told)
    commits = [e for e in result.events if e.kind == REFORM_PLAN and e.drone in alive]
    assert len(commits) == alive.size
    # From the commit on, each survivor's setpoint is its row of the plan at that tick.
    rows = _ticks(result, plan.committed_at)
    want = plan.transition.position(result.time[rows])
    np.testing.assert_allclose(result.setpoints[rows][:, alive, :3], want, rtol=0, atol=1e-12)
    assert row.agree and row.same_assignment and row.false_declarations == 0
    assert row.collisions == 0 and np.isfinite(row.reform_from_fault_s)


def test_a_silent_pair_is_declared_one_timeout_on_and_lands_by_the_contact_rules(
    instance: rb.Instance,
) -> None:
    flight = dr.fly_detected(instance, "grid", rb.SPACING, "distance", "radio", "perfect")
    p, result = flight.planner, flight.result
    rules = ContactRules()
    alive = np.setdiff1d(np.arange(9), instance.failed)
    # The last packets left at the tick before the fault; the first tick at which more
    # than the timeout has passed since then declares them, at every survivor.
    last = dr.FAIL_AT - DT
    k = np.arange(100) * DT
    declared = k[k - last > rules.heartbeat_timeout + 1e-9][0]
    np.testing.assert_allclose(p.declared_at[np.ix_(alive, instance.failed)], declared)
    lost = [e for e in result.events if e.kind == RADIO_LOST]
    assert sorted(e.drone for e in lost) == list(instance.failed)
    # The silent drones heard nobody for as long: out, they hold, then descend.
    rows = _ticks(result, dr.FAIL_AT)
    t = result.time[rows]
    z0 = instance.positions[instance.failed, 2]
    down = np.maximum(t - declared - rules.hold_after, 0.0)[:, None]
    z = np.maximum(z0[None] - rules.land_speed * down, 0.0)
    np.testing.assert_allclose(result.setpoints[rows][:, instance.failed, 2], z, atol=1e-12)
    np.testing.assert_allclose(
        result.setpoints[rows][:, instance.failed, :2],
        np.broadcast_to(instance.positions[instance.failed, :2], (t.size, 2, 2)),
        atol=1e-12,
    )
    assert flight.row.agree and flight.row.collisions == 0


def test_gossiped_heartbeats_keep_bursts_from_declaring_healthy_drones(
    instance: rb.Instance,
) -> None:
    # Over bursty links (bursts of 4 packets on average, some longer than the timeout),
    # a drone whose only news of another is that drone's own packets declares healthy
    # drones gone; with every packet carrying its sender's news, none is.
    args = (instance, "grid", rb.SPACING, "distance", "engine", "bursty")
    direct = dr.fly_detected(*args, gossip=False).row
    gossiped = dr.fly_detected(*args).row
    assert direct.false_declarations > 0 and not direct.agree
    assert gossiped.false_declarations == 0 and gossiped.agree and gossiped.same_assignment
    assert gossiped.collisions == 0


def test_the_same_seed_flies_the_same_and_the_rows_are_json_ready(
    instance: rb.Instance,
) -> None:
    args = (instance, "grid", rb.SPACING, "time", "engine", "lossy")
    a, b = dr.fly_detected(*args), dr.fly_detected(*args)
    np.testing.assert_array_equal(a.result.states, b.result.states)
    assert a.row == b.row
    d = a.row.to_dict()
    assert d["links"] == "lossy" and d["gossip"] is True and d["fault"] == "engine"


def test_gossiped_declarations_reach_every_survivor_within_the_links_delay() -> None:
    # In the 27-drone cube over bursty links some survivors miss a falling drone's
    # packets for a second; told by the others, every survivor declares it within the
    # largest delay plus jitter (60 ms, two ticks) and a tick of the first declaration.
    cube = rb.Swarm("cube-3x3x3", "cube", 27)
    inst = rb.instances((cube,), seed=0)[0]
    flight = dr.fly_detected(inst, "cube", rb.SPACING, "distance", "engine", "bursty")
    alive = np.setdiff1d(np.arange(27), inst.failed)
    seen = flight.planner.declared_at[np.ix_(alive, inst.failed)]
    assert np.all(seen.max(axis=0) - seen.min(axis=0) <= 3 * DT + 1e-9)
    row = flight.row
    assert row.agree and row.same_assignment and row.false_declarations == 0
    assert row.collisions == 0
