"""Reconfiguration after several failures, on what each survivor detects (Publication V).

The thesis (section 5.5) reforms a leaderless swarm after several drones fail; it does
not say how the survivors learn of the failures. Here each drone learns only from the
packets it receives (``planning.radio``), and builds its own plan from what it knows.
Ours (``docs/reconfiguration.md``):

- **Links**: every drone listens to every other (a leaderless swarm: no tree to follow).
- **Detection, per listener**: drone ``i`` declares drone ``j`` gone when the failure
  detector (``planning.detection``) finds ``j`` falling in the packets ``i`` holds from
  it, or when ``i`` has had no news of ``j`` for ``heartbeat_timeout`` while still
  hearing some other drone (a drone that hears nobody cannot tell its own radio from
  everyone else's, and declares nobody). Declarations are final.
- **Gossip**: news of ``j`` is a packet from ``j``, or a packet from any drone ``k``
  saying when ``k`` last had news of ``j``: every packet carries its sender's table of
  those times (field ``alive``, N values), in the manner of gossip-style failure
  detection (van Renesse, Minsky and Hayden, Middleware 1998). A burst on the link
  ``j -> i`` alone then no longer makes ``i`` declare ``j``. Every packet also carries
  whom its sender has declared gone (field ``gone``), and a receiver declares them too:
  a survivor that missed a falling drone's packets learns of it from the others within
  the same ``settle`` window, so the survivors commit to the same set.
- **Commit**: a drone plans once the set of drones it has declared has not grown for
  ``settle`` seconds, so that failures that happen together are planned for together.
  Its plan: the survivors it knows of take the slots of the same shape regenerated for
  their number at the same spacing, centred on their centroid, by the assignment
  method; each flies its straight line from the commit time
  (``planning.trajectories.plan_transition``). The inputs are the old slots, or the
  drone's previous plan, and the set it knows: drones that know the same set at the same
  tick compute the same plan.
- **Cut off**: a drone that has heard nobody for ``heartbeat_timeout`` says it is out
  (status ``OUT``), hovers ``hold_after`` seconds and lands at ``land_speed``, as a
  follower of the formation tree does (``ContactRules``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from formflight.dynamics import layout as L
from formflight.planning.assignment import assign
from formflight.planning.base import Inbox, Links
from formflight.planning.detection import DetectorSettings, FailureDetector
from formflight.planning.radio import IN_FORMATION, OUT, ContactRules
from formflight.planning.recovery import FAILURE_DETECTED, RADIO_LOST
from formflight.planning.shapes import formation
from formflight.planning.trajectories import Profile, Transition, plan_transition
from formflight.result import Event

REFORM_PLAN = "reform_plan"
_EPS = 1e-9  # tick times are sums of floats


@dataclass(frozen=True)
class ReformRule:
    """How a survivor plans the new formation (``docs/reconfiguration.md``).

    Attributes
    ----------
    shape : str
        Shape family of the new formation (``planning.shapes``).
    spacing : float
        Its spacing [m].
    method : str
        Assignment method (``planning.assignment.METHODS``).
    max_speed : float
        Speed limit of every drone [m/s].
    profile : {"linear", "min_jerk"}
    synchronized : bool
        All moves start and end together.
    settle : float
        A drone commits once its set of declared drones has not grown for this long [s].
    gossip : bool
        Packets carry their sender's news of the others (default); False: a drone's
        only news of another is that drone's own packets.
    """

    shape: str
    spacing: float
    method: str
    max_speed: float = 1.0
    profile: Profile = "min_jerk"
    synchronized: bool = True
    settle: float = 0.5
    gossip: bool = True


@dataclass(frozen=True)
class ReformPlan:
    """One plan: who survives in it, and their moves (rows in ``survivors`` order)."""

    gone: np.ndarray
    survivors: np.ndarray
    transition: Transition
    committed_at: float


def plan_reform(
    starts: np.ndarray, gone: np.ndarray, rule: ReformRule, start_time: float
) -> ReformPlan:
    """The plan of a drone that knows the drones ``gone`` (N,) bool have left.

    Parameters
    ----------
    starts : ndarray (N, 3)
        Where each drone is taken to be when the moves begin [m]; rows of gone drones
        are not read.
    gone : ndarray (N,) of bool
    rule : ReformRule
    start_time : float
        When the moves begin [s].
    """
    survivors = np.flatnonzero(~gone)
    a = starts[survivors]
    slots = formation(rule.shape, survivors.size, rule.spacing, a.mean(axis=0))
    slot = assign(a, slots, rule.method)  # type: ignore[arg-type]  # the rule's method
    moves = plan_transition(
        a, slots[slot], rule.max_speed, rule.profile, rule.synchronized, start_time
    )
    return ReformPlan(gone.copy(), survivors, moves, start_time)


class ReconfigurationPlanner:
    """Hover on the old slots; reform when, and as, each drone learns of failures.

    Parameters
    ----------
    slots : ndarray (N, 3)
        The formation every drone starts in [m; world].
    rule : ReformRule
    detector : DetectorSettings
    rules : ContactRules
        ``heartbeat_timeout``, and what a cut-off drone does.
    names : tuple of str
        Drone ids, for the event details.

    Attributes
    ----------
    declared_at : ndarray (N, N)
        ``[i, j]``: when drone ``i`` declared drone ``j`` gone [s]; inf if it has not.
    plans : list of ReformPlan
        Every distinct plan committed, in the order they were made.
    plan_of : ndarray (N,) of int
        Each drone's current plan in ``plans``; -1 while it has none.
    events : list of Event
        ``failure_detected`` / ``radio_lost`` at each drone's first declaration by
        anyone, and ``reform_plan`` at each drone's commit.
    """

    def __init__(
        self,
        slots: np.ndarray,
        rule: ReformRule,
        detector: DetectorSettings,
        rules: ContactRules,
        names: tuple[str, ...],
    ) -> None:
        self.slots = np.asarray(slots, dtype=float)
        n = self.slots.shape[0]
        self.rule = rule
        self.rules = rules
        self.names = names
        receiver, sender = np.nonzero(~np.eye(n, dtype=bool))
        self._links = Links(receiver, sender)
        self._rows = np.arange(receiver.size)
        self._detector = FailureDetector(detector, receiver.size)
        self._alive = np.full((n, n), -np.inf)  # [i, j]: newest news drone i has of j [s]
        self.declared_at = np.full((n, n), np.inf)
        self._grew_at = np.full(n, -np.inf)
        self.plans: list[ReformPlan] = []
        self.plan_of = np.full(n, -1, dtype=np.int64)
        self._out_at = np.full(n, np.inf)  # when each drone found itself cut off
        self._hold = np.zeros((n, 3))  # where a cut-off drone hovers
        self.events: list[Event] = []
        self._started = False
        self._out = np.empty((n, L.N_SETPOINT))

    @property
    def links(self) -> Links:
        """Every drone listens to every other."""
        return self._links

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        """Declare, commit, then each drone's point on its own plan."""
        t = inbox.time
        radio = inbox.radio
        radio.listen(self._links.receiver, self._links.sender, self._links)
        n = self.slots.shape[0]
        radio.carry("alive", n, -np.inf)
        radio.carry("gone", n, 0.0)
        if self._started:  # at t = 0 no packet says anything yet
            self._declare(t, radio.receive(self._rows, acted=True))
        self._started = True
        self._commit(t)
        out = self._out
        out[:, 3] = 0.0
        out[:, :3] = self.slots
        for k, plan in enumerate(self.plans):
            mine = np.flatnonzero(self.plan_of == k)
            if mine.size:
                row = np.searchsorted(plan.survivors, mine)
                out[mine, :3] = plan.transition.position(t)[row]
        cut = np.isfinite(self._out_at)
        if np.any(cut):
            out[cut, :3] = self._hold[cut]
            down = np.maximum(t - self._out_at[cut] - self.rules.hold_after, 0.0)
            out[cut, 2] = np.maximum(self._hold[cut, 2] - self.rules.land_speed * down, 0.0)
        status = np.where(cut, OUT, IN_FORMATION)
        np.fill_diagonal(self._alive, t)
        gone = np.isfinite(self.declared_at).astype(float)
        radio.publish(np.arange(n), plan=out, status=status, alive=self._alive, gone=gone)
        return out

    def _declare(self, t: float, heard: Any) -> None:
        n = self.slots.shape[0]
        rcv, snd = self._links.receiver, self._links.sender
        falling = np.zeros(rcv.size, dtype=bool)
        falling[self._detector.update(heard.sent_at, heard.state, heard.flown, heard.heard)] = True
        timeout = self.rules.heartbeat_timeout + _EPS
        hears = np.zeros(n, dtype=bool)
        hears[rcv[t - heard.sent_at <= timeout]] = True
        self._cut_off(t, ~hears)
        # News: the packets held, and the tables they carry (rows grouped by receiver).
        direct = np.full((n, n), -np.inf)
        direct[rcv, snd] = heard.sent_at
        np.maximum(self._alive, direct, out=self._alive)
        if self.rule.gossip:
            relayed = heard.alive.reshape(n, n - 1, n).max(axis=1, initial=-np.inf)
            np.maximum(self._alive, relayed, out=self._alive)
            told = (heard.gone.reshape(n, n - 1, n) > 0).any(axis=1)[rcv, snd]
        else:
            told = np.zeros(rcv.size, dtype=bool)
        # Silence counts from the start of the run for a drone never heard of.
        quiet = t - np.maximum(self._alive[rcv, snd], 0.0)
        known = np.isfinite(self.declared_at[rcv, snd])
        silent = (quiet > timeout) & hears[rcv] & ~known
        new = (falling | silent | told) & ~known & ~np.isfinite(self._out_at[rcv])
        for m in np.flatnonzero(new):
            i, j = int(rcv[m]), int(snd[m])
            if not np.isfinite(self.declared_at[:, j]).any():
                self.events.append(self._notice(t, i, j, bool(falling[m])))
            self.declared_at[i, j] = t
            self._grew_at[i] = t

    def _notice(self, t: float, i: int, j: int, falling: bool) -> Event:
        by, newest = self.names[i], self._alive[i, j]
        if falling:
            return Event(t, FAILURE_DETECTED, j, f"{self.names[j]}: falling, seen by {by}")
        last = "never heard of" if not np.isfinite(newest) else f"newest news {newest:.3f} s"
        return Event(t, RADIO_LOST, j, f"{self.names[j]}: no news reached {by} ({last})")

    def _cut_off(self, t: float, deaf: np.ndarray) -> None:
        new = deaf & ~np.isfinite(self._out_at)
        for i in np.flatnonzero(new):
            self._out_at[i] = t
            self._hold[i] = self._out[i, :3]  # where it was flying when it gave up

    def _commit(self, t: float) -> None:
        gone = np.isfinite(self.declared_at)
        planned = np.zeros_like(gone)
        has = self.plan_of >= 0
        if np.any(has):
            planned[has] = np.stack([self.plans[k].gone for k in self.plan_of[has]])
        due = (
            np.any(gone != planned, axis=1)
            & (t - self._grew_at >= self.rule.settle - _EPS)
            & ~np.isfinite(self._out_at)
        )
        made: dict[tuple[bytes, int], int] = {}
        for i in np.flatnonzero(due):
            key = (gone[i].tobytes(), int(self.plan_of[i]))
            if key not in made:
                made[key] = len(self.plans)
                self.plans.append(plan_reform(self._starts(int(i), t), gone[i], self.rule, t))
            self.plan_of[i] = made[key]
            plan = self.plans[made[key]]
            left = ", ".join(self.names[j] for j in np.flatnonzero(plan.gone))
            self.events.append(
                Event(t, REFORM_PLAN, int(i), f"{plan.survivors.size} survivors, without {left}")
            )

    def _starts(self, i: int, t: float) -> np.ndarray:
        """Where drone ``i`` takes every drone to be at ``t``: its plan's, else the slots."""
        k = int(self.plan_of[i])
        if k < 0:
            return self.slots
        plan = self.plans[k]
        starts = self.slots.copy()
        starts[plan.survivors] = plan.transition.position(t)
        return starts
