"""``run(scenario) -> SimResult``: the multi-rate loop (docs/simulation.md).

The planner runs in Python at ``dt_planner``; between its ticks the compiled
``kernel.advance`` runs the controller at ``dt_control`` and the RK4 plant at
``dt_physics`` for all drones. No file I/O and no plotting here.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from formflight._version import __version__
from formflight.control.base import ControllerDesign
from formflight.dynamics import layout as L
from formflight.dynamics.deck import DS_Z, NO_DECK
from formflight.dynamics.mixer import MIXER_KINDS, mixer_matrix
from formflight.dynamics.model import PLANT_KINDS
from formflight.dynamics.params import pack
from formflight.errors import DivergenceError, InvalidArgumentError
from formflight.io.checks import check_log_memory
from formflight.io.controller import design_controller
from formflight.io.plants import mismatched_plants
from formflight.io.scenario import Scenario
from formflight.planning.base import NO_LINKS, NO_MESSAGES, Inbox, Messages, Planner
from formflight.planning.default import default_planner
from formflight.planning.landing import Simulate
from formflight.planning.radio import Radio
from formflight.result import DIVERGED, FLYING, LANDED, Event, LinkStats, LogChunk, SimResult
from formflight.simulation import kernel as K
from formflight.simulation.law_kernel import loops_for_kind
from formflight.simulation.messages import link_settings
from formflight.simulation.probe import probe_scenario

Progress = Callable[[float, float], None]
# Samples a sink's buffer holds at least: about 16 MB at 10,000 drones.
DEFAULT_CHUNK_SAMPLES = 8


class LogSink(Protocol):
    """Where a streaming run sends its logged samples (``run(..., sink=)``).

    ``write`` gets each chunk of consecutive samples once, in time order; its
    arrays are views of a buffer the run reuses, valid only during the call.
    """

    def write(self, chunk: LogChunk) -> None: ...


def probe_simulator(
    scenario: Scenario, controller: str | ControllerDesign | None = None
) -> Simulate:
    """The landing guidance's probe flights: one drone of ``scenario`` under ``controller``.

    Returns ``simulate(duration, planner)``, which runs ``probe_scenario`` for
    ``duration`` [s] under ``planner`` (``planning.landing.Simulate``).
    """

    def simulate(duration: float, planner: Planner) -> SimResult:
        return run(probe_scenario(scenario, duration), controller, planner)

    return simulate


def drawn_winds(scenario: Scenario) -> list[tuple[float, float, np.ndarray]]:
    """Each wind's start, end [s] and force [N] as this run flies them.

    A wind with ``strength_scale``, ``heading_spread`` or ``start_jitter`` draws, from
    the scenario's seed (its own stream, so no other draw moves), three uniforms per
    wind in file order: the force times a factor in ``strength_scale``; its horizontal
    part turned about z by an angle in [-spread, spread]; start and end moved together
    by up to ``start_jitter`` either way, no earlier than t = 0. The others fly as
    written, and with no random wind nothing is drawn.
    """
    winds = scenario.winds
    out = [(w.start, w.end, np.array(w.force, dtype=float)) for w in winds]
    if not any(w.random for w in winds):
        return out
    rng = np.random.default_rng([scenario.seed, 0x3D1])
    u = rng.random((len(winds), 3))
    for e, w in enumerate(winds):
        if not w.random:
            continue
        lo, hi = w.strength_scale
        force = out[e][2] * (lo + (hi - lo) * u[e, 0])
        turn = w.heading_spread * (2.0 * u[e, 1] - 1.0)
        c, s = np.cos(turn), np.sin(turn)
        force[:2] = c * force[0] - s * force[1], s * force[0] + c * force[1]
        shift = max(w.start_jitter * (2.0 * u[e, 2] - 1.0), -w.start)
        out[e] = (w.start + shift, w.end + shift, force)
    return out


def _wind_tables(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    n = scenario.n_drones
    table = np.zeros((len(scenario.winds), K.N_WIND_COLS))
    mask = np.zeros((len(scenario.winds), n), dtype=np.bool_)
    for e, (w, (start, end, force)) in enumerate(
        zip(scenario.winds, drawn_winds(scenario), strict=True)
    ):
        table[e, K.W_T0] = start
        table[e, K.W_T1] = end
        table[e, K.W_SHAPE] = K.WIND_GUST if w.shape == "gust" else K.WIND_STEP
        table[e, K.W_FX : K.W_FX + 3] = force
        mask[e, list(w.drones)] = True
    return table, mask


def _noise_std(scenario: Scenario) -> np.ndarray:
    std = np.zeros(L.N_STATE)
    std[L.VEL_BODY] = scenario.noise.velocity
    std[L.RATE_BODY] = scenario.noise.angular_rate
    std[L.ATTITUDE] = scenario.noise.attitude
    std[L.POS] = scenario.noise.position
    return std


def run(
    scenario: Scenario,
    controller: str | ControllerDesign | None = None,
    planner: Planner | None = None,
    progress: Progress | None = None,
    *,
    sink: LogSink | None = None,
    chunk_samples: int = DEFAULT_CHUNK_SAMPLES,
) -> SimResult:
    """Simulate a scenario.

    Parameters
    ----------
    scenario : Scenario
    controller : str or ControllerDesign, optional
        Override the scenario's controller: a name (``"lqr"``, ``"smc"``,
        ``"pid"`` or a law registered with
        ``control.registry.register_controller``), designed from the
        scenario's table for it, or a designed controller object (the
        interface of ``control.base``, e.g. ``design_lqr_integral``'s result
        with your own weights), flown as it is. The result records its name.
    planner : Planner, optional
        The high-level controller (``planning.base.Planner``: its ``links``,
        ``setpoints`` and ``events``, docs/planners.md); default the scenario's
        formation tree if it has one, else the drones' waypoint lists.
    progress : callable(t, duration), optional
        Called after every planner period with the simulated time [s].
    sink : LogSink, optional
        Stream the logs instead of keeping them: the loop logs into a buffer of
        ``chunk_samples`` samples (more where one planner period logs more) and
        hands each full buffer to ``sink.write`` as a ``LogChunk``, so memory
        stays bounded whatever the duration (``simulation.stream.stream_run`` writes
        them to a result file). The samples are those the in-memory run logs.
    chunk_samples : int
        Samples per chunk with a ``sink``.

    Returns
    -------
    SimResult
        The logged trajectories (every ``dt_log``), each drone's outcome and
        the events, with the scenario's text, seed and controller. With a
        ``sink``, ``time`` holds every sample time but the four log arrays
        hold no samples (shape ``(0, N, ...)``): the samples went to the sink.

    Raises
    ------
    DivergenceError
        A drone diverged and ``simulation.on_divergence`` is ``"error"``.
    InvalidArgumentError
        A controller object whose memory is not ``(N, memory_size)``.

    Examples
    --------
    >>> import formflight
    >>> scenario = formflight.load_scenario("step-response").replace(duration=1.5)
    >>> result = formflight.run(scenario, controller="smc")
    >>> result.controller, result.states.shape
    ('smc', (151, 1, 12))
    >>> ticks = []
    >>> _ = formflight.run(scenario, progress=lambda t, duration: ticks.append(t))
    >>> len(ticks), ticks[-1]  # one call per planner period (0.05 s)
    (30, 1.5)
    """
    sim = scenario.simulation
    n = scenario.n_drones
    if sink is None:
        check_log_memory(scenario)
    rng = np.random.default_rng(scenario.seed)
    # The noise key first, so it does not depend on the number of drones.
    noise_key = np.uint64(rng.integers(0, 2**63 - 1))
    plants = mismatched_plants(scenario, rng)
    if controller is None or isinstance(controller, str):
        design = design_controller(
            scenario.controller, scenario.model, sim.dt_control, controller, scenario.source
        )
    else:
        design = controller
    # A registered law flies in the loop compiled for it, a built-in one in the kernel's own.
    loops = loops_for_kind(design.kind)
    if planner is None:
        planner = default_planner(scenario, probe_simulator(scenario, controller))
    elif not isinstance(planner, Planner):
        raise InvalidArgumentError(
            f"a {type(planner).__name__} lacks links, events or setpoints "
            "(subclass planning.base.PlannerBase for the defaults)",
            source="planner",
        )

    state = np.zeros((n, L.N_STATE))
    for i, d in enumerate(scenario.drones):
        state[i, L.POS] = d.initial_position
        state[i, L.PSI] = d.initial_yaw
    memory = np.ascontiguousarray(design.initial_memory(state), dtype=float)
    if memory.shape != (n, design.memory_size):
        # The compiled loop does not check bounds.
        raise InvalidArgumentError(
            f"controller {design.name!r}: initial_memory gave shape {memory.shape}, "
            f"not {(n, design.memory_size)}"
        )
    saturated = np.zeros(n, dtype=np.bool_)
    status = np.full(n, FLYING, dtype=np.int64)
    airborne = state[:, L.Z] > _surface_at_start(scenario, state) + K.AIRBORNE_HEIGHT
    contact = np.full((n, K.N_CONTACT_COLS), np.nan)
    contact[:, K.C_REASON] = K.REASON_NONE
    contact[:, K.C_ON_DECK] = 0.0
    fail_time = np.full((n, L.N_ROTOR), np.inf)
    for f in scenario.rotor_failures:
        fail_time[f.drone, f.rotor] = min(fail_time[f.drone, f.rotor], f.time)
    wind, wind_mask = _wind_tables(scenario)

    substeps = round(sim.dt_control / sim.dt_physics)
    per_tick = round(sim.dt_planner / sim.dt_control)
    log_every = round(sim.dt_log / sim.dt_control)
    total = round(scenario.duration / sim.dt_control)
    n_log = total // log_every + 1
    widths = (L.N_STATE, L.N_SETPOINT, L.N_INPUT, L.N_ROTOR)
    if sink is None:
        rows = n_log
    else:
        # Room for every sample one planner period logs, so a chunk never splits a call.
        rows = min(n_log, max(int(chunk_samples), per_tick // log_every + 2))
    logs = [np.zeros((rows, n, w)) for w in widths]
    offset = 0  # the sample held in the buffer's first row
    common = (
        substeps,
        sim.dt_physics,
        pack(list(plants), n),
        MIXER_KINDS[sim.mixer],
        np.linalg.inv(mixer_matrix(scenario.model, sim.mixer)),
        design.kind,
        design.packed(),
        sim.dt_control,
    )
    tail = (
        fail_time,
        wind,
        wind_mask,
        _noise_std(scenario),
        noise_key,
        sim.ground_altitude,
        NO_DECK if scenario.deck is None else scenario.deck.packed(),
        sim.touchdown_speed_limit,
        sim.max_landing_tilt,
        sim.max_tilt,
        sim.on_divergence == "crash",
        log_every,
    )
    # What each drone flies before the planner's first tick: its start pose.
    flying = np.column_stack([state[:, L.POS], state[:, L.PSI]])
    links = NO_LINKS  # checked against N whenever the planner gives new ones
    radio = Radio(n, link_settings(scenario), sim.dt_planner)
    for k0 in range(0, total, per_tick):
        t = k0 * sim.dt_control
        radio.begin_tick(t, state, flying)
        if planner.links is not links:
            links = planner.links
            links.check(n)
        radio.listen(links.receiver, links.sender, links)
        messages = NO_MESSAGES if links.receiver.size == 0 else _messages(radio)
        inbox = Inbox(t, state.copy(), messages, radio)
        setpoint = _checked_setpoints(planner.setpoints(inbox), n)
        flying = setpoint.copy()  # the planner may reuse its array
        last = k0 + per_tick >= total
        if sink is not None:
            first = -(-k0 // log_every)  # the first sample this call logs
            if (k0 + per_tick) // log_every - offset >= rows:
                _flush(sink, logs, offset, first - offset, sim.dt_log)
                offset = first
        args = (state, memory, saturated, status, airborne, contact, k0, per_tick, last,
                *common, setpoint, *tail, offset, *logs)  # fmt: skip
        K.advance(PLANT_KINDS[sim.plant], args, loops)
        if np.any(status == DIVERGED):
            i = int(np.flatnonzero(status == DIVERGED)[0])
            reason = K.REASON_NAMES[int(contact[i, K.C_REASON])]
            raise DivergenceError(
                f"drone {scenario.drones[i].id} diverged at t = {contact[i, K.C_TIME]:.3f} s "
                f'({reason}); set simulation.on_divergence = "crash" to mark it crashed instead',
                source=scenario.source,
            )
        if progress is not None:
            progress((k0 + per_tick) * sim.dt_control, scenario.duration)
    if sink is not None:
        _flush(sink, logs, offset, n_log - offset, sim.dt_log)
        logs = [np.zeros((0, n, w)) for w in widths]

    return SimResult(
        time=np.arange(n_log) * sim.dt_log,
        states=logs[0],
        setpoints=logs[1],
        inputs=logs[2],
        rotor_thrusts=logs[3],
        drone_ids=tuple(d.id for d in scenario.drones),
        plant=plants,
        status=status.copy(),
        touchdown_time=np.where(np.isnan(contact[:, K.C_SPEED]), np.nan, contact[:, K.C_TIME]),
        touchdown_speed=contact[:, K.C_SPEED].copy(),
        touchdown_horizontal_speed=contact[:, K.C_HSPEED].copy(),
        touchdown_position=contact[:, [K.C_DX, K.C_DY]].copy(),
        on_deck=contact[:, K.C_ON_DECK] == 1.0,
        events=_events(scenario, status, contact, planner.events),
        links=None if radio.perfect else _link_stats(radio),
        scenario_name=scenario.name,
        scenario_text=scenario.to_toml(),
        controller=design.name,
        seed=scenario.seed,
        settling_band=scenario.metrics.settling_band,
        version=__version__,
        case=scenario.case,
        step_time=scenario.metrics.step_time,
    )


def _flush(sink: LogSink, logs: list[np.ndarray], first: int, count: int, dt_log: float) -> None:
    """Hand the buffer's first ``count`` rows, samples ``first`` on, to the sink."""
    if count <= 0:
        return
    time = (first + np.arange(count)) * dt_log  # as np.arange(n_log) * dt_log, element for element
    sink.write(LogChunk(first, time, *(log[:count] for log in logs)))


def _messages(radio: Radio) -> Messages:
    """What each drone holds on each link the loop listens to, as the tick starts."""
    receiver, sender, sent_at, state, flown = radio.messages()
    if receiver.size == 0:
        return NO_MESSAGES
    return Messages(receiver, sender, sent_at, state, flown)


def _link_stats(radio: Radio) -> LinkStats:
    s = radio.stats
    mean, p95, largest = s.age_summary()
    return LinkStats(s.sent, s.delivered, s.lost, s.late, mean, p95, largest)


def _checked_setpoints(setpoint: np.ndarray, n: int) -> np.ndarray:
    """A planner's setpoints as the kernel reads them: ``(N, 4)`` float64, C order."""
    out = np.ascontiguousarray(setpoint, dtype=np.float64)  # no copy when they already are
    if out.shape != (n, L.N_SETPOINT):
        raise InvalidArgumentError(
            f"shape {np.shape(setpoint)}, not ({n}, {L.N_SETPOINT})",
            source="planner",
            key="setpoints",
        )
    return out


def _surface_at_start(scenario: Scenario, state: np.ndarray) -> np.ndarray:
    """Height of the surface under each drone at t = 0 [m]: the deck's or the ground's."""
    ground = np.full(state.shape[0], scenario.simulation.ground_altitude)
    if scenario.deck is None:
        return ground
    centre = scenario.deck.state(0.0)
    over = scenario.deck.covers(0.0, state[:, L.X : L.Y + 1])
    return np.where(over, centre[DS_Z], ground)


def _events(
    scenario: Scenario, status: np.ndarray, contact: np.ndarray, planned: Sequence[Event] = ()
) -> tuple[Event, ...]:
    events = [*planned] + [
        Event(
            f.time,
            "rotor_failure",
            f.drone,
            f"rotor {f.rotor + 1} of {scenario.drones[f.drone].id}",
        )
        for f in scenario.rotor_failures
        if f.time <= scenario.duration
    ]
    modes = {"both": "sending and receiving", "send": "sending", "receive": "receiving"}
    events += [
        Event(
            f.time, "radio_failure", f.drone, f"{scenario.drones[f.drone].id} stops {modes[f.mode]}"
        )
        for f in scenario.radio_failures
        if f.time <= scenario.duration
    ]
    for w in scenario.winds:
        drone = w.drones[0] if len(w.drones) == 1 else -1
        events.append(Event(w.start, "wind", drone, f"{w.shape} {list(w.force)} N until {w.end} s"))
    # Only the drones with a contact or a motor cut, in drone order (the sort below is stable).
    ended = ~np.isnan(contact[:, K.C_CUT_TIME]) | ~np.isnan(contact[:, K.C_TIME])
    for i in np.flatnonzero(ended).tolist():
        cut = contact[i, K.C_CUT_TIME]
        if not np.isnan(cut):
            detail = "runaway attitude: the failsafe cut the motors"
            events.append(Event(float(cut), "motor_cut", i, detail))
        if np.isnan(contact[i, K.C_TIME]):
            continue
        reason = int(contact[i, K.C_REASON])
        speed = contact[i, K.C_SPEED]
        if reason in (K.REASON_NONFINITE, K.REASON_ATTITUDE):
            kind = "divergence"
            detail = K.REASON_NAMES[reason]
        else:
            kind = "touchdown" if status[i] == LANDED else "crash"
            where = "deck" if contact[i, K.C_ON_DECK] == 1.0 else "ground"
            detail = f"{speed:.3f} m/s onto the {where}, tilt {contact[i, K.C_TILT]:.3f} rad"
            if reason == K.REASON_SIDE:
                detail = f"{K.REASON_NAMES[reason]} at {speed:.3f} m/s"
        events.append(Event(float(contact[i, K.C_TIME]), kind, i, detail))
    return tuple(sorted(events, key=lambda e: (e.time, e.drone)))
