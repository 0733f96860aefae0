"""Soft landing of a formation on a moving, oscillating deck (Publication III, section 5.3).

The thesis's leader "takes the feedback of translational coordinates from the
movable surface and adjusts its position accordingly", and each follower
tracks the leader's trail with its offset. It gives no guidance law; this one
is ours (docs/landing.md):

1. **Approach.** The leader's target is its pad on the deck, ``approach_height``
   above the deck's surface. It first climbs where it took off until it is
   half the approach height above the deck's highest point, so that no drone
   meets the deck's side, then flies there under the formation's travel speed
   limit; the followers, loosely coupled, follow at their offsets, which are
   the pads' offsets, so each arrives over its own pad.
2. **Align.** The leader measures its pad's position and its own (GPS-like,
   every planner tick). Once its horizontal error stays within
   ``align_tolerance``, and every drone's error to its own pad within
   ``formation_tolerance`` (each drone reports it up the tree), for
   ``align_time``, and its deck estimate has converged, it starts down.
3. **Descend.** Its height above the deck follows ``h' = -max(touchdown_speed,
   h / descent_time_constant)``: exponential from the approach height, then
   a constant ``touchdown_speed`` relative to the deck, to ``overshoot``
   below the surface so that contact is certain.

Tracking a moving target with position setpoints alone lags. The deck's
motion is a ramp plus sinusoids: the leader fits that family to the deck
centre positions it has measured (``planning.deck_estimator``) and
pre-compensates the fit with the closed loop's own response, identified by
flying one drone of the same plant and controller (``LoopIdentifier``, with a
``Simulate`` function its caller gives: the simulator sits above planning and
builds those probe runs, ``simulation.probe``): the
ramp is led by the loop's lag time, each sinusoid is scaled by ``1/|G(jw)|``
and advanced by ``-arg G(jw)``. An integral of the measured pad error (gain
``integral_gain``) removes what the model misses.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from formflight.dynamics import layout as L
from formflight.dynamics.deck import DS_X, DS_Y, DS_Z, Deck
from formflight.errors import ScenarioError
from formflight.planning.base import Inbox, Planner, PlannerBase
from formflight.planning.deck_estimator import DeckEstimator

if TYPE_CHECKING:  # io and the result are read here, never imported at run time
    from formflight.io.scenario import Scenario
    from formflight.io.schema import LandingSpec
    from formflight.result import SimResult

# Flies one nominal drone of the scenario's plant and controller, hovering at
# PROBE_HOVER clear of everything, for a duration [s] under a planner, and returns
# the run (``simulation.run.probe_simulator`` makes one).
Simulate = Callable[[float, Planner], "SimResult"]

APPROACH, ALIGN, DESCEND = 0, 1, 2
PHASE_NAMES = ("approach", "align", "descend")
# Identification: a 0.1 m probe (small enough to stay linear), six periods of
# which the last three are fitted, a 10 s ramp of 0.5 m/s.
_PROBE_AMPLITUDE = 0.1
_PROBE_PERIODS, _FIT_PERIODS = 6, 3
_RAMP_SPEED, _RAMP_TIME = 0.5, 10.0
PROBE_HOVER = (0.0, 0.0, 5.0)


@dataclass(frozen=True)
class LoopResponse:
    """How one drone's closed loop follows a moving position setpoint.

    Attributes
    ----------
    lag_xy, lag_z : float
        Steady lag behind a ramp, horizontal and vertical: position trails the
        setpoint by ``speed * lag`` [s].
    gain_y, gain_z : complex
        Frequency response ``G(jw)`` of y at the sway and z at the heave
        frequency (1 where the deck does not oscillate).
    """

    lag_xy: float
    lag_z: float
    gain_y: complex
    gain_z: complex


class _Probe(PlannerBase):
    """A planner that flies one drone along a given setpoint function of time."""

    def __init__(self, setpoint: Callable[[float], np.ndarray]) -> None:
        self._f = setpoint

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        return np.asarray(self._f(inbox.time), dtype=float).reshape(1, L.N_SETPOINT)


class LoopIdentifier:
    """Identifies one drone's closed loop by simulation, each probe flown once.

    ``simulate`` flies one drone of the scenario's plant, controller and rates
    (nominal, no noise): a ramp in x and in z for the lags, a sinusoid in y or
    z for the gain at a frequency (least squares over the last periods). Gains
    are cached by frequency rounded to 1 mHz.
    """

    def __init__(self, simulate: Simulate) -> None:
        self._simulate = simulate
        self._gains: dict[tuple[int, float], complex] = {}
        self.lag_xy = self._ramp(L.SP_X)
        self.lag_z = self._ramp(L.SP_Z)

    def _fly(self, duration: float, setpoint: Callable[[float], np.ndarray]) -> SimResult:
        return self._simulate(duration, _Probe(setpoint))

    def _ramp(self, axis: int) -> float:
        hover = np.array([*PROBE_HOVER, 0.0])

        def f(t: float) -> np.ndarray:
            out = hover.copy()
            out[axis] += _RAMP_SPEED * t
            return out

        res = self._fly(_RAMP_TIME, f)
        tail = res.time > _RAMP_TIME - 2.0
        lag = _RAMP_SPEED * res.time[tail] + PROBE_HOVER[axis] - res.positions[tail, 0, axis]
        return float(lag.mean() / _RAMP_SPEED)

    def gain(self, axis: int, frequency: float) -> complex:
        """``G(jw)`` of setpoint to position along ``axis`` at ``frequency`` [Hz]; 1 at 0."""
        if frequency <= 0.0:
            return complex(1.0)
        key = (axis, round(frequency, 3))
        if key in self._gains:
            return self._gains[key]
        w = 2.0 * math.pi * frequency
        hover = np.array([*PROBE_HOVER, 0.0])

        def f(t: float) -> np.ndarray:
            out = hover.copy()
            out[axis] += _PROBE_AMPLITUDE * math.sin(w * t)
            return out

        periods = _PROBE_PERIODS / frequency
        res = self._fly(periods, f)
        t = res.time
        tail = t > periods - _FIT_PERIODS / frequency
        basis = np.column_stack([np.sin(w * t[tail]), np.cos(w * t[tail]), np.ones(tail.sum())])
        (a, b, _), *_ = np.linalg.lstsq(basis, res.positions[tail, 0, axis] - PROBE_HOVER[axis])
        self._gains[key] = complex(a, b) / _PROBE_AMPLITUDE
        return self._gains[key]

    def response(self, deck: Deck) -> LoopResponse:
        """The loop's response to the motion of ``deck``."""
        return LoopResponse(
            lag_xy=self.lag_xy,
            lag_z=self.lag_z,
            gain_y=self.gain(L.SP_Y, deck.sway_frequency if deck.sway_amplitude > 0 else 0.0),
            gain_z=self.gain(L.SP_Z, deck.heave_frequency if deck.heave_amplitude > 0 else 0.0),
        )


def identify_response(simulate: Simulate, deck: Deck) -> LoopResponse:
    """The closed loop's ramp lags and its gains at the deck's frequencies (``LoopIdentifier``)."""
    return LoopIdentifier(simulate).response(deck)


def compensated_pad(deck: Deck, response: LoopResponse, t: float) -> np.ndarray:
    """The setpoint ``[x, y, z]`` whose closed-loop response is the deck's centre at time t.

    Each part of the deck's motion is inverted through ``response``: the ramp
    led by the lag, each sinusoid scaled by ``1/|G|`` and shifted by ``-arg G``.
    """
    x0, y0, z0 = deck.position
    vx, vy = deck.velocity
    ws = 2.0 * math.pi * deck.sway_frequency
    wh = 2.0 * math.pi * deck.heave_frequency
    gy, gz = response.gain_y, response.gain_z
    sway = deck.sway_amplitude / abs(gy) * math.sin(ws * t + deck.sway_phase - np.angle(gy))
    heave = deck.heave_amplitude / abs(gz) * math.sin(wh * t + deck.heave_phase - np.angle(gz))
    lead = t + response.lag_xy
    return np.array([x0 + vx * lead, y0 + vy * lead + sway, z0 + heave])


def descent_height(spec: LandingSpec, s: float) -> float:
    """Height above the deck ``s`` seconds into the descent [m] (rule 3; negative below it).

    ``h' = -h / tau`` from the approach height down to ``h* = v tau``, then
    ``h' = -v`` (``v`` the touchdown speed), and it stops ``overshoot`` below
    the surface.
    """
    h0, tau, v = spec.approach_height, spec.descent_time_constant, spec.touchdown_speed
    knee = min(v * tau, h0)
    s_knee = tau * math.log(h0 / knee)
    if s < 0.0:
        return h0
    if s < s_knee:
        return h0 * math.exp(-s / tau)
    return max(knee - v * (s - s_knee), -spec.overshoot)


class LandingGuidance(PlannerBase):
    """The leader's mission: approach, align over and descend onto its pad (rules 1-3).

    A leader planner for ``HierarchyPlanner``: only the leader's row of its
    ``(N, 4)`` output is meaningful. Each tick it measures the deck's centre
    (``deck.state``, position only), and it leads the deck by the motion a
    ``DeckEstimator`` fits to those measurements (refitted every
    ``REFIT_PERIOD`` and on each phase change), through the loop response of
    ``identifier`` at the fitted frequencies. It starts down only once the
    fit has converged: two fits a second apart predict the same deck motion
    over the next ``PREDICTION_SPAN`` to within ``CONVERGED_TOLERANCE``.

    Parameters
    ----------
    deck : Deck
        The real deck, read only as the measured centre position.
    identifier : LoopIdentifier
    spec : LandingSpec
    leader : int
        Index of the leader.
    pads : ndarray (N, 2)
        Every drone's pad relative to the deck centre [m].
    dt : float
        Planner period [s].
    """

    REFIT_PERIOD = 1.0  # s
    PREDICTION_SPAN = 5.0  # s
    CONVERGED_TOLERANCE = 0.01  # m
    BLEND_TIME = 1.0  # s, at most REFIT_PERIOD

    def __init__(
        self,
        deck: Deck,
        identifier: LoopIdentifier,
        spec: LandingSpec,
        leader: int,
        pads: np.ndarray,
        dt: float,
    ) -> None:
        self.deck = deck
        self.identifier = identifier
        self.spec = spec
        self.leader = leader
        self.pads = np.asarray(pads, dtype=float)
        self.pad = self.pads[leader]
        self._n = self.pads.shape[0]
        self._dt = dt
        self.phase = APPROACH
        self._aligned_since = math.inf
        self.descent_start = math.nan
        self._integral = np.zeros(2)
        self._worst_pad_error = math.inf  # until the drones have reported
        self._home: np.ndarray | None = None
        self._climbed = False
        self._deck_top = -math.inf
        self.estimator = DeckEstimator(deck.length, deck.width)
        self.model: Deck | None = None
        self.converged = False
        self._previous: tuple[Deck, LoopResponse] | None = None
        self._fitted_at = -math.inf
        self.response = LoopResponse(identifier.lag_xy, identifier.lag_z, 1.0 + 0j, 1.0 + 0j)

    def _refit(self, t: float, phase_changed: bool) -> None:
        if self.model is None or phase_changed or t - self._fitted_at >= self.REFIT_PERIOD:
            model = self.estimator.model()
            if self.model is not None:
                # Converged: the new fit predicts what the last one did, over the
                # next few seconds (the descent's span), to within CONVERGED_TOLERANCE.
                ahead = t + np.linspace(0.0, self.PREDICTION_SPAN, 31)
                gap = np.abs(model.state(ahead)[:, :3] - self.model.state(ahead)[:, :3]).max()
                self.converged = bool(gap < self.CONVERGED_TOLERANCE)
            self._previous = None if self.model is None else (self.model, self.response)
            self.model = model
            self._fitted_at = t
            if phase_changed:  # the sinusoids' inverse, at the frequencies fitted so far
                self.response = self.identifier.response(self.model)

    def _target(self, t: float) -> np.ndarray:
        """The compensated deck centre, blended from the previous fit over ``BLEND_TIME``.

        A new fit or new gains move the target by a step; a step would count as
        a new target upstream and hold the loosely coupled followers back
        (rule 3 of planning.hierarchy), so the target moves over smoothly.
        """
        assert self.model is not None
        new = compensated_pad(self.model, self.response, t)
        if self._previous is None:
            return new
        alpha = min(1.0, (t - self._fitted_at) / self.BLEND_TIME)
        old = compensated_pad(*self._previous, t)
        return old + alpha * (new - old)

    def report(self, inbox: Inbox) -> np.ndarray:
        """Each drone's horizontal distance to its own pad ``(N,)`` [m], from its own
        estimate and its own sight of the deck (``planning.hierarchy.Reporting``)."""
        centre = self.deck.state(inbox.time)[[DS_X, DS_Y]]
        return np.linalg.norm(centre + self.pads - inbox.own_state[:, [L.X, L.Y]], axis=1)

    def reported(self, value: float) -> None:
        """The largest pad error in the formation, as it reached the leader [m]."""
        self._worst_pad_error = value

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        """The leader's setpoint for this tick, in row ``leader`` of an ``(N, 4)`` array."""
        t = inbox.time
        spec = self.spec
        me = inbox.own_state[self.leader]
        centre = self.deck.state(t)[[DS_X, DS_Y, DS_Z]]  # the measurement
        self.estimator.update(t, centre)
        self._deck_top = max(self._deck_top, float(centre[2]))
        error = centre[:2] + self.pad - me[[L.X, L.Y]]
        near = float(np.linalg.norm(error)) < spec.integral_radius
        if near:
            limit = spec.integral_limit
            self._integral = np.clip(self._integral + spec.integral_gain * error * self._dt,
                                     -limit, limit)  # fmt: skip
        phase = self.phase
        if self.phase == APPROACH and near:
            self.phase = ALIGN
        if self.phase == ALIGN:
            # Every drone over its own pad: the largest pad error, reported up the tree.
            aligned = bool(
                np.linalg.norm(error) <= spec.align_tolerance
                and self._worst_pad_error <= spec.formation_tolerance
            )
            self._aligned_since = min(self._aligned_since, t) if aligned else math.inf
            if t - self._aligned_since >= spec.align_time and self.converged:
                self.phase = DESCEND
                self.descent_start = t
        self._refit(t, self.phase != phase)
        s = t - self.descent_start if self.phase == DESCEND else -1.0
        # The height profile is led by the vertical lag, like the deck's ramp; the
        # lead grows from 0 over the first lag time so the start has no jump (a jump
        # would hold the loosely coupled followers back, rule 3 of planning.hierarchy).
        h = descent_height(spec, s + min(s, self.response.lag_z) if s >= 0.0 else s)
        target = self._target(t)
        out = np.zeros((self._n, L.N_SETPOINT))
        out[self.leader, :2] = target[:2] + self.pad + self._integral
        if self._home is None:
            self._home = me[[L.X, L.Y]].copy()
        self._climbed |= bool(me[L.Z] >= self._deck_top + 0.5 * spec.approach_height)
        if not self._climbed:
            out[self.leader, :2] = self._home  # climb first: never fly into the deck's side
        out[self.leader, 2] = target[2] + h
        return out


def landing_guidance(scenario: Scenario, leader: int, simulate: Simulate) -> LandingGuidance:
    """The scenario's landing guidance for its leader, with the loop response identified.

    ``simulate`` flies the identification probes (``Simulate``); the simulator
    passes ``simulation.run.probe_simulator(scenario, controller)``.
    """
    if scenario.deck is None or scenario.landing is None:
        raise ScenarioError(
            "landing guidance needs [deck] and [landing] tables",
            source=scenario.source,
            key="landing",
        )
    pads = np.array([d.pad for d in scenario.drones])  # the loader checks each has one
    return LandingGuidance(
        scenario.deck,
        LoopIdentifier(simulate),
        scenario.landing,
        leader,
        pads,
        scenario.simulation.dt_planner,
    )
