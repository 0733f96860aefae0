"""The scenario file schema (TOML, ``schema_version = 1``), validated by pydantic.

These models are the I/O edge only: ``io.scenario`` turns a validated file
into the frozen ``Scenario`` the simulator reads. Every model forbids unknown
keys, rejects NaN and infinity, and does not coerce types (a string is not a
number).
"""

from __future__ import annotations

import inspect
import math
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from formflight.control.lqr import design_lqr_integral
from formflight.control.smc import design_smc_pd
from formflight.errors import ScenarioError
from formflight.io.validation import key_and_problem, plain_data

# The spec objects a scenario can be built from in Python (``io.scenario.scenario_from_spec``),
# one per table of the file.
__all__ = [
    "SCHEMA_VERSION",
    "BurstSpec",
    "CommunicationSpec",
    "ControllerSpec",
    "DeckSpec",
    "DroneSpec",
    "DroneLinksSpec",
    "DronesSpec",
    "EventSpec",
    "FailureDetectionSpec",
    "FormationSpec",
    "FormationTableSpec",
    "LQRSpec",
    "LinkSpec",
    "LandingSpec",
    "MetricsSpec",
    "MismatchSpec",
    "NoiseSpec",
    "OscillationSpec",
    "RadioFailureSpec",
    "RotorFailureSpec",
    "SMCSpec",
    "ScenarioSpec",
    "SimulationSpec",
    "VehicleSpec",
    "WaypointSpec",
    "WindSpec",
]

SCHEMA_VERSION = 1

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Probability = Annotated[float, Field(ge=0, le=1)]
# Positions, offsets, sizes and speeds are bounded by 1,000 km (ours): farther than any
# swarm flies, and near enough that squared distances stay far from overflow (at 1e300 m
# the planner's neighbour search overflowed into a traceback).
MAX_COORDINATE = 1e6
Coordinate = Annotated[float, Field(ge=-MAX_COORDINATE, le=MAX_COORDINATE)]
Vec3 = Annotated[list[Coordinate], Field(min_length=3, max_length=3)]
Vec2 = Annotated[list[Coordinate], Field(min_length=2, max_length=2)]
Force = Annotated[list[float], Field(min_length=3, max_length=3)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)

    def __init__(self, **data: Any) -> None:
        # Built in Python (``DroneSpec(offset=(1.0, 0.0, 0.0))``): tuples and numpy values
        # stand for TOML's arrays and numbers, and a bad value is the one-line error a
        # file gives, its key path starting at this class.
        try:
            super().__init__(**plain_data(data, keep_models=True))
        except ValidationError as exc:
            key, problem = key_and_problem(exc, prefix=type(self).__name__)
            raise ScenarioError(problem, key=key) from None

    # Validating a file or a dict must not come through here (it would wrap a nested
    # table's error in its parent's): pydantic calls an ``__init__`` so marked only when
    # the model is built in Python, as it does its own.
    __init__.__pydantic_base_init__ = True  # type: ignore[attr-defined]


class SimulationSpec(_Strict):
    """``[simulation]``: rates, plant and ground."""

    dt_physics: Positive = 0.001
    dt_control: Positive = 0.005
    dt_planner: Positive = 0.05
    dt_log: Positive = 0.01
    plant: Literal["nonlinear", "linear"] = "nonlinear"
    mixer: Literal["plus", "cross"] = "plus"
    on_divergence: Literal["error", "crash"] = "error"
    max_tilt: Annotated[float, Field(gt=0, lt=1.5707963)] = 1.4
    ground_altitude: Coordinate = 0.0
    touchdown_speed_limit: Positive = 0.5
    max_landing_tilt: Positive = 0.35


class VehicleSpec(_Strict):
    """``[vehicle]`` and per-drone ``plant`` tables: ``QuadParams`` fields, all optional."""

    g: Positive | None = None
    arm: Positive | None = None
    mass: Positive | None = None
    jx: Positive | None = None
    jy: Positive | None = None
    jz: Positive | None = None
    k_mt: Positive | None = None
    j_mp: NonNegative | None = None
    k_wt: NonNegative | None = None
    max_rotor_thrust: Positive | None = None
    rotor_radius: Positive | None = None
    drone_radius: Positive | None = None
    air_density: Positive | None = None


def _default(design: Any, option: str) -> Any:
    """A design function's default for one of its options, as a table's default.

    The controller tables share their options' defaults with the design
    functions of ``formflight.control``, which are their one home: a scenario
    and a call from Python cannot disagree.
    """
    value = inspect.signature(design).parameters[option].default
    return list(value) if isinstance(value, tuple) else value


class LQRSpec(_Strict):
    """``[controller.lqr]``: weights of eq. (40) and the design options."""

    design: Literal["discrete", "continuous"] = "discrete"
    integral_error: Literal["reference_model", "setpoint"] = _default(
        design_lqr_integral, "integral_error"
    )
    q_integral: Annotated[list[NonNegative], Field(min_length=3, max_length=3)] = [10.0] * 3
    q_state: Annotated[list[NonNegative], Field(min_length=12, max_length=12)] = [
        10.0, 10.0, 10.0, 0.1, 0.1, 0.1, 100.0, 100.0, 1.0, 10.0, 10.0, 10.0,
    ]  # fmt: skip
    r: Annotated[list[Positive], Field(min_length=4, max_length=4)] = [1.0, 300.0, 300.0, 300.0]
    integral_limit: Positive = _default(design_lqr_integral, "integral_limit")


class SMCSpec(_Strict):
    """``[controller.smc]``: gains of SMC-PD, eqs (46)-(61); the defaults are ours.

    Attributes
    ----------
    kp, kd : float
        PD gains of eq. (46) on the horizontal position error, as a desired
        acceleration [(m/s^2)/m, (m/s^2)/(m/s)].
    max_tilt : float
        Tilt limit of the attitude reference [rad].
    lead : bool
        Whether the lead compensator of eq. (47) is in series with the PD.
    lead_zero, lead_pole : float
        Its zero and pole, ``G(s) = (s + z)/(s + p)``, ``0 < z < p`` [rad/s].
    c : list of 4 float
        Sliding surface slopes c_alpha of eq. (48), ``[T, Mx, My, Mz]`` [1/s].
    k : list of 4 float
        Reaching rates k_alpha, our scale on K_alpha of eq. (61)
        [m/s^2, rad/s^2, rad/s^2, rad/s^2].
    beta : list of 4 float
        Boundary layer widths beta_alpha of eq. (50) [m/s, rad/s, rad/s, rad/s].
    """

    kp: Positive = _default(design_smc_pd, "kp")
    kd: Positive = _default(design_smc_pd, "kd")
    max_tilt: Annotated[float, Field(gt=0, lt=1.5707963)] = _default(design_smc_pd, "max_tilt")
    lead: bool = _default(design_smc_pd, "lead")
    lead_zero: Positive = _default(design_smc_pd, "lead_zero")
    lead_pole: Positive = _default(design_smc_pd, "lead_pole")
    c: Annotated[list[Positive], Field(min_length=4, max_length=4)] = _default(design_smc_pd, "c")
    k: Annotated[list[Positive], Field(min_length=4, max_length=4)] = _default(design_smc_pd, "k")
    beta: Annotated[list[Positive], Field(min_length=4, max_length=4)] = _default(
        design_smc_pd, "beta"
    )

    @model_validator(mode="after")
    def _lead_ordered(self) -> SMCSpec:
        if self.lead_zero >= self.lead_pole:
            raise ValueError(
                f"lead_zero ({self.lead_zero}) must be below lead_pole ({self.lead_pole})"
            )
        return self


class ControllerSpec(_Strict):
    """``[controller]``: which low-level controller, and its settings.

    ``type`` is ``"lqr"``, ``"smc"`` or the name of a registered law
    (``control.registry``); a table ``[controller.NAME]`` holds a registered
    law's parameters, which its design function checks (``io.controller``,
    when the scenario is loaded), so other keys are allowed here.
    """

    model_config = ConfigDict(extra="allow", strict=True, allow_inf_nan=False, frozen=True)

    type: str = "lqr"
    lqr: LQRSpec = LQRSpec()
    smc: SMCSpec = SMCSpec()


class NoiseSpec(_Strict):
    """``[sensor_noise]``: standard deviations of the measured state."""

    velocity: NonNegative = 0.0
    angular_rate: NonNegative = 0.0
    attitude: NonNegative = 0.0
    position: NonNegative = 0.0


class MismatchSpec(_Strict):
    """``[mismatch]``: seeded per-drone scale factors on the plant (uniform in [lo, hi])."""

    mass_scale: Annotated[list[Positive], Field(min_length=2, max_length=2)] = [1.0, 1.0]
    inertia_scale: Annotated[list[Positive], Field(min_length=2, max_length=2)] = [1.0, 1.0]

    @model_validator(mode="after")
    def _ordered(self) -> MismatchSpec:
        for name in ("mass_scale", "inertia_scale"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise ValueError(f"{name}: lower bound {lo} exceeds upper bound {hi}")
        return self


class MetricsSpec(_Strict):
    """``[metrics]``: settling band and collision distance."""

    settling_band: Annotated[float, Field(gt=0, lt=1)] = 0.02
    collision_distance: Positive | None = None
    step_time: NonNegative | None = None


class WaypointSpec(_Strict):
    """One waypoint: from ``time`` on, the setpoint is ``position`` and ``yaw``."""

    time: NonNegative
    position: Vec3
    yaw: float = 0.0


class DroneSpec(_Strict):
    """One drone (``[[drones.list]]``) or the defaults for all (``[drones.defaults]``)."""

    id: str | None = None
    parent: str | None = None
    offset: Vec3 | None = None
    initial_position: Vec3 | None = None
    initial_yaw: float | None = None
    waypoints: list[WaypointSpec] | None = None
    plant: VehicleSpec | None = None
    pad: Vec2 | None = None

    @model_validator(mode="after")
    def _sorted(self) -> DroneSpec:
        if self.waypoints:
            times = [w.time for w in self.waypoints]
            if times != sorted(times):
                raise ValueError("waypoints: times must be in increasing order")
        return self


class DronesSpec(_Strict):
    """``[drones]``: layered drone definitions.

    ``list`` may be left out only where ``[formation]`` generates the drones;
    its entries then override generated drones by id (``io.scenario``).
    """

    defaults: DroneSpec = DroneSpec()
    list: Annotated[list[DroneSpec], Field(default_factory=list)]


class FormationSpec(_Strict):
    """``[formation]`` as the simulator reads it: a leader-follower tree's flight settings."""

    coupling: Literal["tight", "loose"] = "tight"
    safe_distance: Positive = 0.8
    max_speed: Positive = 1.0


# The most drones a [formation] may generate (ours): the run-size rule of io.checks judges
# real runs; this only keeps a typo in `count` from allocating gigabytes first.
MAX_GENERATED = 1_000_000
# The shape families of planning.shapes (a test keeps the two lists equal).
ShapeName = Literal["line", "v", "grid", "ring", "hex", "cube", "shell"]
Name = Annotated[str, Field(min_length=1)]


class FormationTableSpec(FormationSpec):
    """``[formation]`` as written: the flight settings and, optionally, the keys that
    generate the drones (``planning.formations``; ``docs/formations.md``).

    Each key is checked here on its own; the rules between them (a shape or
    slots, branching or levels, sizes that add up to ``count``) are the
    generator's, checked when the scenario is resolved.
    """

    shape: ShapeName | None = None
    slots: Annotated[list[Vec3], Field(min_length=1, max_length=MAX_GENERATED)] | None = None
    count: Annotated[int, Field(ge=1, le=MAX_GENERATED)] | None = None
    spacing: Annotated[float, Field(gt=0, le=MAX_COORDINATE)] | None = None
    branching: Annotated[int, Field(ge=1)] | None = None
    levels: Annotated[list[Annotated[int, Field(ge=1)]], Field(min_length=1)] | None = None
    parent_rule: Literal["breadth_first", "nearest"] | None = None
    level_names: Annotated[list[Name], Field(min_length=1)] | None = None
    start: Literal["below", "grid"] | None = None
    leader_start: Vec3 | None = None

    @property
    def generates(self) -> bool:
        """Whether this table generates the drones (it names a shape or lists slots)."""
        return self.shape is not None or self.slots is not None

    def flight(self) -> FormationSpec:
        """The flight settings alone, as a formation of listed drones has them."""
        return FormationSpec.model_validate(
            self.model_dump(include=set(FormationSpec.model_fields))
        )


class FailureDetectionSpec(_Strict):
    """``[failure_detection]``: detect engine failures and reform (``docs/failures.md``).

    The thresholds and the latency are ours; see ``planning.detection``.
    """

    tilt: Annotated[float, Field(gt=0, lt=1.5707963)] = 0.6
    altitude_drop: Positive = 0.3
    descent_speed: Positive = 0.5
    latency: NonNegative = 0.2


class BurstSpec(_Strict):
    """Bursty loss: the Gilbert-Elliott two-state chain, one step per packet.

    ``p_bad`` and ``p_good`` are the good-to-bad and bad-to-good transition
    probabilities per packet; ``loss_good`` and ``loss_bad`` the loss probability
    in each state (Gilbert 1960, Elliott 1963; docs/communication.md).
    """

    p_bad: Probability
    p_good: Annotated[float, Field(gt=0, le=1)]
    loss_good: Probability = 0.0
    loss_bad: Probability = 1.0


class _LinkFields(_Strict):
    """The link model's keys, none set: an override changes only the keys it gives."""

    delay: NonNegative | None = None
    jitter: NonNegative | None = None
    loss: Probability | None = None
    range: Positive | None = None
    range_soft: Positive | None = None
    burst: BurstSpec | None = None


class DroneLinksSpec(_LinkFields):
    """``[[communication.drones]]``: the links some drones send on, and their send period."""

    ids: Annotated[list[str], Field(min_length=1)]
    send_period: Positive | None = None


class LinkSpec(_LinkFields):
    """``[[communication.links]]``: the links between two drones (both ways unless
    ``both_ways = false``); wins over ``[[communication.drones]]``."""

    sender: str
    receiver: str
    both_ways: bool = True


class CommunicationSpec(_Strict):
    """``[communication]``: links between drones that can fail (``planning.radio``).

    Without this table links are perfect. Every default is ours
    (docs/communication.md): no delay and no loss, every drone sending at the
    planner rate, and the contact rules of ``planning.radio.ContactRules``.
    """

    send_period: Positive | None = None  # s, default the planner period
    desync: bool = True  # each drone's first packet at a random time within its period
    delay: NonNegative = 0.0  # s
    jitter: NonNegative = 0.0  # s, uniform on [0, jitter]
    loss: Probability = 0.0
    range: Positive | None = None  # m, none: no limit
    range_soft: Positive | None = None  # m, where the delivery probability starts to fall
    burst: BurstSpec | None = None
    extrapolate_for: NonNegative = 0.3  # s
    hold_after: NonNegative = 1.0  # s
    land_after: Positive = 3.0  # s
    land_speed: Positive = 0.3  # m/s
    heartbeat_timeout: Positive = 0.5  # s
    neighbour_radius: Positive = 3.0  # m
    drones: list[DroneLinksSpec] = []
    links: list[LinkSpec] = []


class OscillationSpec(_Strict):
    """A sinusoidal deck motion ``amplitude * sin(2 pi frequency t + phase)``."""

    amplitude: NonNegative = 0.0
    frequency: NonNegative = 0.0
    phase: float = 0.0


class DeckSpec(_Strict):
    """``[deck]``: a level landing deck moving at constant velocity with heave and sway.

    Defaults are ours (docs/landing.md): 1 m/s along x, 0.15 m heave at 0.3 Hz.
    """

    position: Vec3 = [0.0, 0.0, 0.5]
    velocity: Vec2 = [1.0, 0.0]
    size: Annotated[
        list[Annotated[float, Field(gt=0, le=MAX_COORDINATE)]], Field(min_length=2, max_length=2)
    ] = [6.0, 4.0]
    heave: OscillationSpec = OscillationSpec(amplitude=0.15, frequency=0.3)
    sway: OscillationSpec = OscillationSpec()


class LandingSpec(_Strict):
    """``[landing]``: land the formation on its pads on the deck (``planning.landing``).

    Every default is ours (docs/landing.md).
    """

    approach_height: Positive = 1.5  # m above the deck while approaching
    align_tolerance: Positive = 0.05  # m, leader's horizontal pad error to start down
    formation_tolerance: Positive = 0.1  # m, every drone's pad error to start down
    align_time: NonNegative = 1.0  # s held within the tolerance
    descent_time_constant: Positive = 1.5  # s, exponential part of the descent
    touchdown_speed: Positive = 0.1  # m/s relative to the deck, the last part
    overshoot: Positive = 0.1  # m below the surface the profile ends
    integral_gain: NonNegative = 0.5  # 1/s, on the measured pad error
    integral_radius: Positive = 0.5  # m, pad error below which the integral runs
    integral_limit: Positive = 0.5  # m


class RotorFailureSpec(_Strict):
    """``[[events]] type = "rotor_failure"``: an engine stops for good."""

    type: Literal["rotor_failure"]
    time: NonNegative
    drone: str
    rotor: Annotated[int, Field(ge=1, le=4)]


class RadioFailureSpec(_Strict):
    """``[[events]] type = "radio_failure"``: a drone's radio stops for good, it flies on."""

    type: Literal["radio_failure"]
    time: NonNegative
    drone: str
    mode: Literal["both", "send", "receive"] = "both"


class WindSpec(_Strict):
    """``[[events]] type = "wind"``: a world force step or a 1-cos gust on some drones."""

    type: Literal["wind"]
    start: NonNegative
    end: NonNegative
    shape: Literal["step", "gust"] = "step"
    force: Force
    drones: list[str] | Literal["all"] = "all"
    # Drawn per run from the scenario's seed (docs/scenarios.md); the defaults draw nothing.
    strength_scale: Annotated[list[NonNegative], Field(min_length=2, max_length=2)] = [1.0, 1.0]
    heading_spread: Annotated[float, Field(ge=0, le=math.pi)] = 0.0  # rad
    start_jitter: NonNegative = 0.0  # s

    @model_validator(mode="after")
    def _ordered(self) -> WindSpec:
        if self.end <= self.start:
            raise ValueError(f"end ({self.end}) must be after start ({self.start})")
        lo, hi = self.strength_scale
        if hi < lo:
            raise ValueError(f"strength_scale: [{lo}, {hi}] is not [low, high]")
        return self


EventSpec = Annotated[RotorFailureSpec | RadioFailureSpec | WindSpec, Field(discriminator="type")]


class ScenarioSpec(_Strict):
    """A whole scenario file."""

    schema_version: Literal[1]
    name: str
    description: str = ""
    duration: Positive
    seed: Annotated[int, Field(ge=0)] = 0
    simulation: SimulationSpec = SimulationSpec()
    vehicle: VehicleSpec = VehicleSpec()
    controller: ControllerSpec = ControllerSpec()
    sensor_noise: NoiseSpec = NoiseSpec()
    mismatch: MismatchSpec = MismatchSpec()
    metrics: MetricsSpec = MetricsSpec()
    formation: FormationTableSpec | None = None
    failure_detection: FailureDetectionSpec | None = None
    communication: CommunicationSpec | None = None
    deck: DeckSpec | None = None
    landing: LandingSpec | None = None
    drones: DronesSpec | None = None  # required unless [formation] generates the drones
    events: list[EventSpec] = []

    @field_validator("formation", mode="before")
    @classmethod
    def _formation_table(cls, value: object) -> object:
        # A resolved scenario's flight settings (a FormationSpec) stand for the table.
        if isinstance(value, FormationSpec) and not isinstance(value, FormationTableSpec):
            return value.model_dump()
        return value
