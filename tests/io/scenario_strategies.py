"""Hypothesis strategies for valid scenario tables (the dicts ``scenario_from_dict`` reads).

Every draw is a valid scenario by construction: periods that divide each
other, times inside the run, ground below every drone, a formation tree whose
followers have no waypoints (listed, or generated from a shape with some
drones changed), events naming drones that exist, a deck far from the
drones, links whose send periods, heartbeat timeout and contact times keep
their rules, gains inside the ranges the designs accept, and cases that keep all
of that. What varies is every key a file can hold.
"""

from __future__ import annotations

from typing import Any

from hypothesis import strategies as st

from formflight.planning.shapes import SHAPES

_DrawFn = Any


def _floats(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def _vec(draw: _DrawFn, n: int, lo: float, hi: float) -> list[float]:
    return [draw(_floats(lo, hi)) for _ in range(n)]


def _maybe(draw: _DrawFn, table: dict[str, Any], key: str, value: st.SearchStrategy) -> None:
    """Set ``table[key]`` to a drawn value, or leave it to the schema's default."""
    if draw(st.booleans()):
        table[key] = draw(value)


def _periods(draw: _DrawFn) -> tuple[dict[str, Any], float]:
    """``[simulation]`` with periods that divide each other, and a duration that they divide."""
    dt_physics = draw(st.sampled_from([0.0005, 0.001, 0.002]))
    dt_control = dt_physics * draw(st.integers(1, 5))
    dt_planner = dt_control * draw(st.integers(1, 20))
    dt_log = dt_control * draw(st.integers(1, 10))
    duration = dt_planner * draw(st.integers(1, 400))
    sim: dict[str, Any] = {
        "dt_physics": dt_physics,
        "dt_control": dt_control,
        "dt_planner": dt_planner,
        "dt_log": dt_log,
    }
    _maybe(draw, sim, "plant", st.sampled_from(["nonlinear", "linear"]))
    _maybe(draw, sim, "mixer", st.sampled_from(["plus", "cross"]))
    _maybe(draw, sim, "on_divergence", st.sampled_from(["error", "crash"]))
    _maybe(draw, sim, "max_tilt", _floats(0.1, 1.5))
    _maybe(draw, sim, "ground_altitude", _floats(-5.0, 5.0))
    _maybe(draw, sim, "touchdown_speed_limit", _floats(0.1, 2.0))
    _maybe(draw, sim, "max_landing_tilt", _floats(0.1, 1.0))
    return sim, duration


def _vehicle(draw: _DrawFn) -> dict[str, Any]:
    """QuadParams fields near Table 1's, the four rotors always able to hover the model."""
    vehicle: dict[str, Any] = {}
    _maybe(draw, vehicle, "mass", _floats(0.5, 1.2))
    _maybe(draw, vehicle, "arm", _floats(0.1, 0.3))
    for j in ("jx", "jy", "jz"):
        _maybe(draw, vehicle, j, _floats(1e-3, 3e-3))
    _maybe(draw, vehicle, "k_mt", _floats(0.05, 0.2))
    _maybe(draw, vehicle, "max_rotor_thrust", _floats(3.5, 8.0))  # 4 x 3.5 N > 1.2 kg g
    _maybe(draw, vehicle, "drone_radius", _floats(0.1, 0.4))
    return vehicle


def _controller(draw: _DrawFn) -> dict[str, Any]:
    """Both laws' tables with weights and gains well inside what their designs accept."""
    lqr: dict[str, Any] = {}
    _maybe(draw, lqr, "integral_error", st.sampled_from(["reference_model", "setpoint"]))
    _maybe(draw, lqr, "integral_limit", _floats(1.0, 50.0))
    if draw(st.booleans()):
        # A continuous design is only stable as sampled for weights near the defaults
        # (a refusal the design tests check), so drawn weights get the discrete one.
        lqr["design"] = "continuous"
    else:
        _maybe(draw, lqr, "q_integral", st.lists(_floats(0.1, 100.0), min_size=3, max_size=3))
        _maybe(draw, lqr, "q_state", st.lists(_floats(0.01, 100.0), min_size=12, max_size=12))
        _maybe(draw, lqr, "r", st.lists(_floats(0.1, 1000.0), min_size=4, max_size=4))
    smc: dict[str, Any] = {}
    _maybe(draw, smc, "kp", _floats(1.0, 20.0))
    _maybe(draw, smc, "kd", _floats(1.0, 15.0))
    _maybe(draw, smc, "max_tilt", _floats(0.1, 0.6))
    _maybe(draw, smc, "lead", st.booleans())
    if draw(st.booleans()):
        smc["lead_zero"] = draw(_floats(1.0, 5.0))
        smc["lead_pole"] = smc["lead_zero"] * draw(_floats(1.5, 4.0))
    for name, lo, hi in (("c", 1.0, 20.0), ("k", 1.0, 100.0), ("beta", 0.05, 2.0)):
        _maybe(draw, smc, name, st.lists(_floats(lo, hi), min_size=4, max_size=4))
    table: dict[str, Any] = {"lqr": lqr, "smc": smc}
    _maybe(draw, table, "type", st.sampled_from(["lqr", "smc"]))
    return table


def _noise(draw: _DrawFn) -> dict[str, Any]:
    noise: dict[str, Any] = {}
    for name in ("velocity", "angular_rate", "attitude", "position"):
        _maybe(draw, noise, name, _floats(0.0, 0.05))
    return noise


def _mismatch(draw: _DrawFn) -> dict[str, Any]:
    return {
        name: sorted([draw(_floats(0.8, 1.2)), draw(_floats(0.8, 1.2))])
        for name in ("mass_scale", "inertia_scale")
        if draw(st.booleans())
    }


def _waypoints(draw: _DrawFn, duration: float, ground: float) -> list[dict[str, Any]]:
    times = sorted(draw(st.lists(_floats(0.0, 0.999), max_size=4)))
    out = []
    for t in times:
        point: dict[str, Any] = {
            "time": t * duration,
            "position": [*_vec(draw, 2, -20.0, 20.0), ground + draw(_floats(0.0, 30.0))],
        }
        _maybe(draw, point, "yaw", _floats(-3.2, 3.2))
        out.append(point)
    return out


def _drones(
    draw: _DrawFn, duration: float, ground: float, formation: bool
) -> tuple[dict[str, Any], list[str]]:
    """``[drones]``: free drones with their own waypoints, or a leader-follower tree."""
    n = draw(st.integers(1, 6))
    ids = [f"d{i}" for i in range(n)]
    listed = []
    for i, name in enumerate(ids):
        drone: dict[str, Any] = {
            "id": name,
            "initial_position": [*_vec(draw, 2, -20.0, 20.0), ground + draw(_floats(0.0, 30.0))],
        }
        _maybe(draw, drone, "initial_yaw", _floats(-3.2, 3.2))
        if formation and i > 0:
            drone["parent"] = ids[draw(st.integers(0, i - 1))]
            drone["offset"] = _vec(draw, 3, -3.0, 3.0)
        else:
            _maybe(draw, drone, "waypoints", st.just(_waypoints(draw, duration, ground)))
        if draw(st.booleans()):
            # A drone's own plant need not hover (the model's must).
            drone["plant"] = {"mass": draw(_floats(0.3, 1.5))}
        listed.append(drone)
    drones: dict[str, Any] = {"list": listed}
    defaults: dict[str, Any] = {}
    _maybe(draw, defaults, "initial_yaw", _floats(-1.0, 1.0))
    _maybe(draw, defaults, "plant", st.builds(dict, k_wt=_floats(0.5, 1.5)))
    if not formation:
        _maybe(draw, defaults, "waypoints", st.just(_waypoints(draw, duration, ground)))
    if defaults:
        drones["defaults"] = defaults
    return drones, ids


def _generated(
    draw: _DrawFn, duration: float, ground: float
) -> tuple[dict[str, Any], dict[str, Any], list[str]]:
    """A ``[formation]`` that generates its drones, the entries laid over some of them, and
    the drones' ids (``d0`` the leader, then outwards: ``planning.formations``)."""
    shape = draw(st.sampled_from(sorted(SHAPES)))
    count = draw(st.integers(1, 30))
    table: dict[str, Any] = {"shape": shape, "count": count, "spacing": draw(_floats(0.5, 3.0))}
    if count > 1 and draw(st.booleans()):
        # Levels of the tree: the leader alone, then sizes that add up to the rest.
        cuts = sorted(draw(st.sets(st.integers(1, count - 2), max_size=3))) if count > 2 else []
        bounds = [0, *cuts, count - 1]
        table["levels"] = [1, *(b - a for a, b in zip(bounds, bounds[1:], strict=False))]
    else:
        table["branching"] = draw(st.integers(1, 4))
    _maybe(draw, table, "parent_rule", st.sampled_from(["breadth_first", "nearest"]))
    stacked = shape in ("cube", "shell")  # their slots stand above one another
    _maybe(draw, table, "start", st.sampled_from(["grid"] if stacked else ["below", "grid"]))
    if draw(st.booleans()):
        table["leader_start"] = [*_vec(draw, 2, -10.0, 10.0), ground + draw(_floats(0.0, 5.0))]
    ids = [f"d{i}" for i in range(count)]
    entries: list[dict[str, Any]] = []
    if draw(st.booleans()):
        entries.append({"id": "d0", "waypoints": _waypoints(draw, duration, ground)})
    if count > 1 and draw(st.booleans()):
        entries.append({"id": draw(st.sampled_from(ids[1:])), "plant": {"mass": 0.9}})
    return table, {"list": entries}, ids


def _events(draw: _DrawFn, duration: float, ids: list[str]) -> list[dict[str, Any]]:
    events: list[dict[str, Any]] = []
    for _ in range(draw(st.integers(0, 2))):
        events.append(
            {
                "type": "rotor_failure",
                "time": draw(_floats(0.0, 0.999)) * duration,
                "drone": draw(st.sampled_from(ids)),
                "rotor": draw(st.integers(1, 4)),
            }
        )
    for _ in range(draw(st.integers(0, 2))):
        start = draw(_floats(0.0, 0.999)) * duration
        wind: dict[str, Any] = {
            "type": "wind",
            "start": start,
            "end": start + draw(_floats(0.01, 10.0)),
            "force": _vec(draw, 3, -2.0, 2.0),
        }
        _maybe(draw, wind, "shape", st.sampled_from(["step", "gust"]))
        _maybe(draw, wind, "drones", st.just("all") | st.lists(st.sampled_from(ids), unique=True))
        _maybe(draw, wind, "strength_scale", st.lists(_floats(0.0, 3.0), min_size=2,
                                                      max_size=2).map(sorted))  # fmt: skip
        _maybe(draw, wind, "heading_spread", _floats(0.0, 3.14))
        _maybe(draw, wind, "start_jitter", _floats(0.0, 5.0))
        events.append(wind)
    for _ in range(draw(st.integers(0, 2))):
        radio: dict[str, Any] = {
            "type": "radio_failure",
            "time": draw(_floats(0.0, 0.999)) * duration,
            "drone": draw(st.sampled_from(ids)),
        }
        _maybe(draw, radio, "mode", st.sampled_from(["both", "send", "receive"]))
        events.append(radio)
    return events


def _link_keys(draw: _DrawFn, table: dict[str, Any]) -> None:
    """The link model's keys, each drawn or left out (in an override: the base's value)."""
    _maybe(draw, table, "delay", _floats(0.0, 0.5))
    _maybe(draw, table, "jitter", _floats(0.0, 0.5))
    _maybe(draw, table, "loss", _floats(0.0, 1.0))
    if draw(st.booleans()):
        table["range"] = draw(_floats(1.0, 1000.0))
        # range_soft needs a range in its own table, below it.
        _maybe(draw, table, "range_soft", _floats(0.05, 0.95).map(lambda f: f * table["range"]))
    if draw(st.booleans()):
        burst: dict[str, Any] = {
            "p_bad": draw(_floats(0.0, 1.0)),
            "p_good": draw(_floats(0.01, 1.0)),
        }
        _maybe(draw, burst, "loss_good", _floats(0.0, 1.0))
        _maybe(draw, burst, "loss_bad", _floats(0.0, 1.0))
        table["burst"] = burst


def _communication(draw: _DrawFn, dt_planner: float, ids: list[str]) -> dict[str, Any]:
    """``[communication]`` with drone and link overrides: send periods of whole planner
    ticks, a heartbeat timeout beyond the longest, contact times in order."""
    period = st.integers(1, 6).map(lambda k: k * dt_planner)
    table: dict[str, Any] = {}
    _maybe(draw, table, "send_period", period)
    _maybe(draw, table, "desync", st.booleans())
    _link_keys(draw, table)
    drones = []
    for _ in range(draw(st.integers(0, 2))):
        entry: dict[str, Any] = {
            "ids": draw(st.lists(st.sampled_from(ids), min_size=1, max_size=3, unique=True))
        }
        _link_keys(draw, entry)
        _maybe(draw, entry, "send_period", period)
        drones.append(entry)
    if drones:
        table["drones"] = drones
    links = []
    for _ in range(draw(st.integers(0, 2)) if len(ids) > 1 else 0):
        sender, receiver = draw(st.lists(st.sampled_from(ids), min_size=2, max_size=2, unique=True))
        link: dict[str, Any] = {"sender": sender, "receiver": receiver}
        _maybe(draw, link, "both_ways", st.booleans())
        _link_keys(draw, link)
        links.append(link)
    if links:
        table["links"] = links
    longest = max([dt_planner, table.get("send_period", 0.0)] +
                  [d.get("send_period", 0.0) for d in drones])  # fmt: skip
    if longest >= 0.5 or draw(st.booleans()):  # 0.5 s, the default timeout
        table["heartbeat_timeout"] = longest * draw(_floats(1.01, 10.0))
    if draw(st.booleans()):
        extrapolate = draw(_floats(0.0, 1.0))
        hold = extrapolate + draw(_floats(0.0, 2.0))
        table |= {
            "extrapolate_for": extrapolate,
            "hold_after": hold,
            "land_after": hold + draw(_floats(0.01, 3.0)),
        }
    _maybe(draw, table, "land_speed", _floats(0.05, 2.0))
    _maybe(draw, table, "neighbour_radius", _floats(0.1, 10.0))
    return table


def _deck(draw: _DrawFn, ground: float) -> dict[str, Any]:
    """A deck 1 km from every drone, its heave never taking it below the ground."""
    height = ground + draw(_floats(0.5, 3.0))
    return {
        "position": [1000.0, draw(_floats(-10.0, 10.0)), height],
        "velocity": _vec(draw, 2, -3.0, 3.0),
        "size": _vec(draw, 2, 1.0, 10.0),
        "heave": {
            "amplitude": draw(_floats(0.0, 0.45)),
            "frequency": draw(_floats(0.0, 1.0)),
            "phase": draw(_floats(-3.2, 3.2)),
        },
        "sway": {"amplitude": draw(_floats(0.0, 1.0)), "frequency": draw(_floats(0.0, 1.0))},
    }


@st.composite
def scenario_tables(draw: _DrawFn) -> dict[str, Any]:
    """A valid scenario as a dict of a file's tables, with up to two ``cases``."""
    sim, duration = _periods(draw)
    ground = sim.get("ground_altitude", 0.0)
    kind = draw(st.sampled_from(["free", "tree", "generated"]))
    formation = kind != "free"
    if kind == "generated":
        generator, drones, ids = _generated(draw, duration, ground)
    else:
        generator = {}
        drones, ids = _drones(draw, duration, ground, formation)
    tables: dict[str, Any] = {
        "schema_version": 1,
        "name": draw(st.text(min_size=1, max_size=12)),
        "duration": duration,
        "simulation": sim,
        "vehicle": _vehicle(draw),
        "controller": _controller(draw),
        "sensor_noise": _noise(draw),
        "mismatch": _mismatch(draw),
        "drones": drones,
    }
    _maybe(draw, tables, "description", st.text(max_size=40))
    _maybe(draw, tables, "seed", st.integers(0, 2**63 - 1))
    metrics: dict[str, Any] = {}
    _maybe(draw, metrics, "settling_band", _floats(0.005, 0.2))
    _maybe(draw, metrics, "collision_distance", _floats(0.1, 2.0))
    if draw(st.booleans()):
        metrics["step_time"] = draw(_floats(0.0, 0.999)) * duration
    tables["metrics"] = metrics
    if formation:
        table: dict[str, Any] = {}
        _maybe(draw, table, "coupling", st.sampled_from(["tight", "loose"]))
        _maybe(draw, table, "safe_distance", _floats(0.1, 2.0))
        _maybe(draw, table, "max_speed", _floats(0.1, 5.0))
        tables["formation"] = {**table, **generator}
        if draw(st.booleans()):
            tables["failure_detection"] = {
                "tilt": draw(_floats(0.1, 1.5)),
                "latency": draw(_floats(0.0, 1.0)),
            }
    if draw(st.booleans()):
        tables["deck"] = _deck(draw, ground)
    if draw(st.booleans()):
        tables["communication"] = _communication(draw, sim["dt_planner"], ids)
    events = _events(draw, duration, ids)
    if events:
        tables["events"] = events
    cases = {}
    for k in range(draw(st.integers(0, 2))):
        overlay: dict[str, Any] = {"seed": draw(st.integers(0, 1000))}
        _maybe(draw, overlay, "sensor_noise", st.just(_noise(draw)))
        law = st.sampled_from(["lqr", "smc"])
        _maybe(draw, overlay, "controller", st.builds(dict, type=law))
        _maybe(draw, overlay, "mismatch", st.just(_mismatch(draw)))
        _maybe(draw, overlay, "events", st.just(_events(draw, duration, ids)))
        cases[f"case{k}"] = overlay
    if cases:
        tables["cases"] = cases
    return tables
