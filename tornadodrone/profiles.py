"""YAML profiles, validated into typed config.

A profile is one YAML file with a ``name``, a ``seed`` and an ``env`` block (the world and the
task). Later sections (``train``, ``evaluation``, ``flight``) belong to the commands that use
them. Every field has a default, so a profile only states what differs from the defaults; an
unknown or ill-typed field is an error that names the file and the field.

Units are SI and in the field names; angles in profiles are degrees (``_deg``), inside radians.
"""

from __future__ import annotations

import math
import re
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import numpy as np
import yaml
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    StrictInt,
    ValidationError,
    field_validator,
    model_validator,
)

from tornadodrone.errors import FULL_DISK_ERRNOS, BadInputError, refuse_special_file, why_not_a_file, written_whole


class ProfileError(BadInputError):
    """A profile that cannot be used; the message is one line naming the file and the field."""


# Bounds. Every number in a profile is finite (NaN and inf are refused) and lies within a
# physically sane range, so that a typo fails `tornado check` instead of crashing a run later.
# The ranges are generous: they exclude only values no Crazyflie-sized task can mean.
MAX_RATE_HZ = 10_000  # physics or policy rate; the Crazyflie's own loop runs at 1 kHz
MAX_DURATION_S = 3600.0  # an episode, a flight, a period or a timeout
MAX_DISTANCE_M = 100.0  # any length, height or radius in the arena
MAX_SPEED_MPS = 20.0  # pad or drone speed
SEED_MAX = 2**32 - 1  # numpy's and torch's seeding accept 0 <= seed < 2**32
MAX_EPISODES = 10_000  # episodes of one scenario run (traces are kept in memory)
MAX_TRAIN_STEPS = 10**10
MAX_REWARD = 1e6  # magnitude bound on every reward constant

Seed = Annotated[StrictInt, Field(ge=0, le=SEED_MAX, description=f"0 <= seed <= {SEED_MAX}")]
MAX_NAME_BYTES = 200  # a name becomes folder and file names (with a suffix), which may hold 255 bytes


def _plain_name(name: str) -> str:
    if not name.strip():
        raise ValueError("a name that is only spaces names no folder")
    if len(name.encode("utf-8", "surrogateescape")) > MAX_NAME_BYTES:
        raise ValueError(f"longer than {MAX_NAME_BYTES} bytes in UTF-8 (file names hold 255)")
    return name


Name = Annotated[
    str,
    Field(
        min_length=1,
        max_length=100,
        pattern=r"^[^./\\\x00-\x1f\x7f][^/\\\x00-\x1f\x7f]*$",
        description="1-100 characters (at most 200 bytes), no slash, no control character, not only spaces, not "
        "starting with '.' (names folders)",
    ),
    AfterValidator(_plain_name),
]
Duration = Annotated[float, Field(ge=0, le=MAX_DURATION_S)]
Distance = Annotated[float, Field(ge=0, le=MAX_DISTANCE_M)]
Coordinate = Annotated[float, Field(ge=-MAX_DISTANCE_M, le=MAX_DISTANCE_M)]
PositiveDistance = Annotated[float, Field(gt=0, le=MAX_DISTANCE_M)]
Speed = Annotated[float, Field(ge=0, le=MAX_SPEED_MPS)]
RewardConst = Annotated[float, Field(ge=-MAX_REWARD, le=MAX_REWARD)]


def _check_range(owner: BaseModel, names: tuple[str, ...]) -> None:
    """Each ``[low, high]`` field must satisfy ``low <= high`` (the element bounds are the field's own)."""
    for name in names:
        lo, hi = getattr(owner, name)
        if lo > hi:
            raise ValueError(f"{name} must be [low, high] with low <= high, got [{lo}, {hi}]")


def _mentions(annotation: Any, kind: type) -> bool:
    """Whether a field's type admits ``kind`` anywhere (``float | None``, ``tuple[float, float]``...)."""
    if annotation is kind:
        return True
    return any(_mentions(arg, kind) for arg in getattr(annotation, "__args__", ()))


class StrictModel(BaseModel):
    """Every profile section: unknown fields, NaN/inf and a boolean given for a number are refused."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @field_validator("*", mode="before")
    @classmethod
    def _no_bool_as_number(cls, value: Any, info: Any) -> Any:
        # pydantic's lax mode reads true as 1.0 in a float field, and YAML 1.1 reads an unquoted
        # yes/on as true: `size_m: yes` would quietly mean 1 m. (A str field refuses it itself.)
        items = value if isinstance(value, list | tuple) else (value,)
        flag = next((v for v in items if isinstance(v, bool)), None)
        annotation = cls.model_fields[info.field_name].annotation
        numeric = _mentions(annotation, float) or _mentions(annotation, int)
        if flag is not None and numeric and not _mentions(annotation, bool):
            raise ValueError(f"want a number, got {flag}: YAML reads an unquoted yes/no/on/off as true/false")
        return value


PadMotion = Literal["static", "linear", "curved", "complex"]


class PadConfig(StrictModel):
    """The landing pad: a cube whose top is the landing surface, and how it moves."""

    size_m: float = Field(0.5, gt=0, le=10, description="side of the pad cube (0-10 m); its top is the landing surface")
    top_height_m: float = Field(0.5, gt=0, le=10, description="initial height of the pad top above the floor (0-10 m)")
    start_radius_m: Distance = Field(0.5, description="pad starts uniformly within this xy radius of the origin")
    motions: list[PadMotion] = Field(
        ["static"], min_length=1, max_length=16, description="motion families, one drawn per episode"
    )
    max_axis_speed_mps: Speed = Field(0.46, description="bound on each velocity component (0-20 m/s)")
    speed_mps: tuple[Speed, Speed] = Field((0.1, 0.46), description="range of the drawn horizontal speed (0-20 m/s)")
    segment_s: tuple[Duration, Duration] = Field((1.5, 4.0), description="time between sudden direction changes")
    turn_rate_deg_s: tuple[Annotated[float, Field(ge=0, le=3600)], Annotated[float, Field(ge=0, le=3600)]] = Field(
        (15.0, 60.0), description="curved motion: range of turn rates (0-3600 deg/s)"
    )
    region_radius_m: float = Field(
        1.0, gt=0, le=MAX_DISTANCE_M, description="a pad leaving this xy radius turns back towards the origin"
    )
    linear_away_s: Duration = Field(
        0.0, description="linear pads first run straight away from the drone's start this long; 0 = off"
    )
    linear_away_prob: float = Field(
        1.0, ge=0, le=1, description="share of linear episodes that run away first (training mixes chases in)"
    )
    stop_prob: float = Field(
        0.0, ge=0, le=1, description="linear: chance that a direction change is an abrupt stop (at rest until the next)"
    )
    vertical_speed_mps: tuple[Speed, Speed] = Field((0.05, 0.15), description="complex motion: z velocity amplitude")
    period_s: tuple[Duration, Duration] = Field((3.0, 8.0), description="complex motion: periods of the sinusoids")
    tilt_max_deg: float = Field(0.0, ge=0, lt=45, description="complex motion: roll/pitch amplitude of the pad")
    friction_mu: float = Field(0.5, ge=0, le=10, description="Coulomb friction between a landed drone and the pad top")

    @model_validator(mode="after")
    def _ranges(self) -> PadConfig:
        _check_range(self, ("speed_mps", "segment_s", "turn_rate_deg_s", "vertical_speed_mps", "period_s"))
        if self.period_s[0] <= 0:
            raise ValueError("period_s must be positive")
        return self


class TrainingWindConfig(StrictModel):
    """The paper's stochastic training force (eq. 1-2)."""

    episode_prob: float = Field(0.2, ge=0, le=1, description="probability that an episode is windy")
    step_prob: float = Field(0.2, ge=0, le=1, description="in a windy episode, probability of a force at a policy step")
    max_force_n: float = Field(0.005, ge=0, le=10, description="each world-frame component uniform in [-max, max]")


Rpm = Annotated[float, Field(ge=0, le=100_000)]


class ImpellerConfig(StrictModel):
    """A ducted fan on the pad edge blowing across the pad centre, modelled as an axisymmetric jet.

    Force on the drone ``F = force_ref_n * (rpm/rpm_ref)^2 * (r0/b)^2 * exp(-(r/b)^2)`` along the
    jet axis, with ``b = r0 + spread * s`` at axial distance ``s`` and radial distance ``r``.
    ``force_ref_n`` is the drag on a Crazyflie (Cd*A ~ 0.006 m^2) in the exit stream of a 64 mm
    EDF at ``rpm_ref`` (~7.6 m/s exit speed): 0.5 * 1.2 * 0.006 * 7.6^2 ~ 0.2 N.
    """

    rpm: Rpm = Field(0.0, description="impeller speed (0-100000 rpm); 0 switches it off")
    rpm_range: tuple[Rpm, Rpm] | None = Field(
        None, description="training: draw each episode's rpm uniformly in this range instead of `rpm`"
    )
    episode_prob: float = Field(1.0, ge=0, le=1, description="probability that an episode has the impeller on")
    offset_m: float = Field(0.3, ge=0, le=10, description="distance of the nozzle from the pad centre (0-10 m)")
    height_m: float = Field(0.04, ge=-10, le=10, description="nozzle height above the pad top (-10-10 m)")
    azimuth_deg: float = Field(180.0, ge=-360, le=360, description="direction from pad centre to nozzle, pad frame")
    force_ref_n: float = Field(0.2, ge=0, le=100, description="jet force on the drone at rpm_ref (0-100 N)")
    rpm_ref: float = Field(8500.0, gt=0, le=100_000, description="rpm at which force_ref_n is measured")
    nozzle_radius_m: float = Field(0.032, gt=0, le=1, description="nozzle radius r0 (0-1 m)")
    spread: float = Field(0.22, ge=0, le=10, description="growth of the jet half-width per metre downstream")

    @model_validator(mode="after")
    def _rpm_range(self) -> ImpellerConfig:
        if self.rpm_range is not None:
            _check_range(self, ("rpm_range",))
        return self


class WindConfig(StrictModel):
    training: TrainingWindConfig | None = Field(None, description="the paper's random force; absent = off")
    impeller: ImpellerConfig = ImpellerConfig()


class StartConfig(StrictModel):
    """Where an episode starts: the drone hovers above and around the pad."""

    height_above_pad_m: tuple[Distance, Distance] = Field((0.6, 1.5), description="range of the start height")
    radius_m: tuple[Distance, Distance] = Field((0.0, 1.0), description="range of the xy distance from the pad")

    @model_validator(mode="after")
    def _ranges(self) -> StartConfig:
        _check_range(self, ("height_above_pad_m", "radius_m"))
        return self


class LandingConfig(StrictModel):
    """What counts as a landing and what as a crash."""

    max_speed_mps: float = Field(1.0, gt=0, le=MAX_SPEED_MPS, description="largest drone-vs-pad speed at touchdown")
    max_tilt_deg: float = Field(30.0, gt=0, le=180, description="largest drone-vs-pad tilt at touchdown")
    dwell_s: float = Field(0.5, ge=0, le=60, description="time to stay on the pad after touchdown (0-60 s)")
    crash_tilt_deg: float = Field(60.0, gt=0, le=180, description="tilt at which a flying drone has crashed")


ClipRange = Annotated[float, Field(gt=0, le=1000, description="clip range, 0 < range <= 1000")]


class ObservationConfig(StrictModel):
    """Clip ranges; each observation component is clipped to +-range then divided by it (so > 0)."""

    angle_rad: ClipRange = math.pi
    velocity_xy_mps: ClipRange = 3.0
    velocity_z_mps: ClipRange = 2.0
    angular_velocity_rad_s: ClipRange = 10.0
    rel_position_xy_m: ClipRange = 3.0
    rel_position_z_m: ClipRange = 2.0
    rel_velocity_xy_mps: ClipRange = 3.0
    rel_velocity_z_mps: ClipRange = 2.0


class RewardConfig(StrictModel):
    """Constants of the potential-field reward (paper eq. 6-8; see ``env/reward.py``); |each| <= 1e6."""

    far_m: float = Field(2.0, gt=0, le=MAX_DISTANCE_M, description="beyond this distance the reward is tanh(gamma)")
    near_m: float = Field(0.1, gt=0, le=MAX_DISTANCE_M, description="inside this distance the landing terms apply")
    gamma: RewardConst = Field(-1.0, description="reward (before tanh) when farther than far_m")
    alpha: RewardConst = Field(20.0, description="scale of the progress term alpha*(d_prev - d)")
    zeta: RewardConst = Field(0.2, description="attractive potential 1/2*zeta*R^2")
    eta: RewardConst = Field(0.002, description="repulsive potential strength")
    q_max_m: float = Field(0.2, gt=0, le=MAX_DISTANCE_M, description="repulsive potential range")
    beta: RewardConst = Field(0.5, description="penalty below the pad top or near its edge")
    edge_margin_m: Distance = Field(0.05, description="edge penalty inside this margin of the pad edge")
    speed_allow_mps: Speed = Field(0.3, description="relative speed allowed before the speed term bites")
    speed_k: RewardConst = Field(0.5, description="slope of the speed term Delta per m/s above the allowance")
    time_penalty: float = Field(0.0, ge=0, le=MAX_REWARD, description="per-step cost inside the tanh")
    time_penalty_full_mps: Speed = Field(
        0.0,
        description="the time penalty grows with the pad's horizontal speed and is full from this speed on "
        "(a still pad costs no time); 0: full at every speed",
    )
    success_bonus: RewardConst = Field(50.0, description="terminal reward on a successful landing")
    precision_weight: float = Field(
        0.0, ge=0, le=1, description="success reward shrinks by this fraction at an offset of precision_scale_m"
    )
    precision_scale_m: float | None = Field(
        None, gt=0, le=MAX_DISTANCE_M, description="offset where the precision term is full; unset: half the pad side"
    )
    precision_shape: Literal["linear", "exp"] = Field(
        "linear", description="linear: the bonus falls in a straight line to the scale; exp: as exp(-offset/scale)"
    )
    centring_k: RewardConst = Field(
        0.0, description="per-step cost per m of horizontal offset while within centring_height_m above the pad top"
    )
    centring_height_m: float = Field(0.3, gt=0, le=MAX_DISTANCE_M, description="where the centring cost applies")
    action_k: RewardConst = Field(
        0.0, description="per-step cost of the squared action norm (a residual that does not help stays at 0)"
    )
    crash_penalty: RewardConst = Field(-50.0, description="terminal reward on a crash (worse than any run of steps)")


MAX_DELAY_S = 1.0  # longest ring-buffer delay: a ring holds delay * physics_hz measurements per drone


class RealismConfig(StrictModel):
    """Sim-to-real gaps the evaluation turns on: sensor noise, delay, plant mismatch."""

    mocap_noise_m: float = Field(0.0, ge=0, le=1, description="sigma of position noise on drone and pad (0-1 m)")
    latency_s: float = Field(0.0, ge=0, le=10, description="delay of observations (0-10 s)")
    mass_rand: float = Field(0.0, ge=0, lt=1, description="mass drawn uniformly within +-this fraction")
    motor_rand: float = Field(0.0, ge=0, lt=1, description="kf, km drawn uniformly within +-this fraction")
    latency_model: Literal["extrapolate", "delay"] = Field(
        "extrapolate",
        description="extrapolate: read x - latency_s * dx/dt (the old first order); "
        "delay: the measurement of latency_s ago, from a ring at the physics rate",
    )
    command_latency_s: float = Field(
        0.0, ge=0, le=MAX_DELAY_S, description=f"radio delay of setpoints to the onboard PID, 0-{MAX_DELAY_S:g} s"
    )
    pad_velocity: Literal["truth", "mocap"] = Field(
        "truth", description="truth: the pad's true velocity; mocap: finite differences of measured pad positions, "
        "low-passed with pad_velocity_tau_s (as flight estimates it)"
    )
    pad_velocity_tau_s: float = Field(0.05, ge=0, le=10, description="time constant of the pad-velocity low-pass (s)")
    velocity_tau_s: float = Field(
        0.0, ge=0, le=1, description="lag of the onboard velocity estimate: first order on the true velocity (s)"
    )
    velocity_noise_mps: float = Field(0.0, ge=0, le=1, description="sigma of noise on the onboard velocity (m/s)")
    # The drone's own imperfections (tornadodrone.env.onboard): all off is the ideal drone.
    name: str = Field("ideal", max_length=64, description="what this realism is called in run.json and reports")
    onboard_estimator: bool = Field(
        False, description="the onboard controller flies on the onboard Kalman estimate, not on the true state"
    )
    mocap_latency_s: float = Field(
        0.0, ge=0, le=MAX_DELAY_S, description=f"mocap frame to onboard estimator, 0-{MAX_DELAY_S:g} s"
    )
    mocap_bias_m: float = Field(0.0, ge=0, le=0.1, description="sigma of the per-episode mocap origin bias (m)")
    mocap_dropout: float = Field(0.0, ge=0, lt=1, description="probability that a mocap frame is lost")
    acc_noise_mps2: float = Field(0.0, ge=0, le=10, description="sigma of accelerometer noise per predict (m/s^2)")
    acc_bias_mps2: float = Field(0.0, ge=0, le=1, description="sigma of the per-episode accelerometer bias (m/s^2)")
    thrust_tilt_deg: float = Field(
        0.0, ge=0, le=10, description="sigma of the thrust axis' per-episode tilt about body x and y (deg)"
    )
    rotor_spread: float = Field(0.0, ge=0, le=0.3, description="sigma of each rotor's per-episode thrust factor")
    force_noise_n: float = Field(0.0, ge=0, le=0.1, description="std of the coloured force disturbance per axis (N)")
    torque_noise_nm: float = Field(
        0.0, ge=0, le=1e-3, description="std of the coloured torque disturbance per axis (N m)"
    )
    disturbance_tau_s: float = Field(0.2, gt=0, le=10, description="correlation time of the disturbance (s)")
    payload_kg: float = Field(
        0.0, ge=0, le=0.03, description="mass carried beyond the bare cf2x's 27 g: markers, decks (kg)"
    )
    battery_sag_v: float = Field(0.0, ge=0, le=2, description="battery voltage drop at hover load (V)")
    battery_discharge_vps: float = Field(
        0.0, ge=0, le=0.1, description="open-circuit voltage lost per second of hover-load flight (V/s)"
    )
    restitution: float = Field(0.0, ge=0, lt=1, description="share of the normal speed a touchdown bounces back")
    motor_cut_delay_s: float = Field(
        0.0, ge=0, le=1, description="touchdown cuts the motors this long after first contact (s)"
    )

    @model_validator(mode="after")
    def _delay_length(self) -> RealismConfig:
        if self.latency_model == "delay" and self.latency_s > MAX_DELAY_S:
            raise ValueError(f"latency_s: at most {MAX_DELAY_S:g} s with latency_model delay, got {self.latency_s:g}")
        return self


Controller = Literal["dsl", "crazyflie-pid"]
ActionMode = Literal["offset", "residual"]


# The guidance law's speed terms (descend radius, step cap), shared by the agent's guidance and the baseline.
RadiusPerSpeed = Annotated[
    float, Field(ge=0, le=60, description="the radius grows by this times the pad's horizontal speed (0: fixed radius)")
]
SpeedFloor = Annotated[float, Field(ge=0, le=100, description="... counting only the speed above this [m/s]")]
DescendLookahead = Annotated[
    float | None,
    Field(ge=0, le=60, description="measure the radius from where the pad will be this far ahead (unset: lookahead_s)"),
]
FinalPush = Annotated[float, Field(gt=0, le=10, description="below final_height_m, aim this far under the pad top")]
StepCap = Annotated[float, Field(gt=0, le=10, description="target at most this far from the drone")]
SettleSpeed = Annotated[
    float | None,
    Field(gt=0, le=100, description="over a still pad, above final_height_m, hold the height while the drone moves "
                                   "faster than this relative to the pad [m/s] (unset: never hold)"),
]
StillPadSpeed = Annotated[
    float, Field(ge=0, le=100, description="for settle_speed_mps: a pad at most this fast (estimated, m/s) is still")
]
StepPerSpeed = Annotated[
    float, Field(ge=0, le=60, description="the step cap grows by this times the pad's horizontal speed (0: fixed cap)")
]
# The feedback term (tornadodrone.env.action.feedback_step), shared by the agent's guidance and the baseline.
FeedbackGain = Annotated[
    float, Field(ge=0, le=10, description="move the target this many m per m of the drone's horizontal offset from "
                                          "the pad, against it (0: off)"),
]
FeedbackDamping = Annotated[
    float, Field(ge=0, le=10, description="... and this many m per m/s of its horizontal velocity relative to it [s]"),
]
FeedbackMax = Annotated[float, Field(gt=0, le=10, description="... by at most this much per axis [m]")]


# The still-pad gate's fields, gone from the law, with the value that left it off: files written
# with it off (every scenario and run folder, the defaults) still read; one with it on is refused.
REMOVED_GUIDANCE_FIELDS = {"residual_xy_still_mps": 0.0, "residual_xy_full_mps": 0.0, "residual_z_still_gain": 1.0}


class GuidanceConfig(StrictModel):
    """The guidance law a ``residual`` action is added to: the baseline's, fed by the observation.

    Fly over where the pad will be ``lookahead_s`` ahead at ``approach_height_m``; descend once
    within ``descend_radius_m`` (plus ``descend_radius_speed_s`` times the pad's speed above
    ``descend_radius_speed_above_mps``) of where it will be ``descend_lookahead_s`` ahead (unset:
    the aim point); push down below ``final_height_m``, to ``final_push_m`` under the pad top (the
    deeper the push, the shorter the ground-effect float before touchdown); step at most
    ``max_step_m`` plus ``max_step_speed_s`` times the pad's speed above
    ``max_step_speed_above_mps`` (the firmware's position loop
    trails its target by about v / 2 s, so a fixed cap of 0.3 m cannot lead a pad faster than
    about 0.5 m/s; a short step lands a still pad gently); with ``settle_speed_mps`` set, over a
    pad at most ``settle_still_below_mps`` fast and above ``final_height_m``, hold the height while
    the drone moves faster than that relative to the pad, so it crosses to a still pad at the
    height it started and comes down once slow (:func:`tornadodrone.env.action.settle_hold`;
    the still speed is 0.1 m/s because the observation's pad velocity, mocap
    differences through a 50 ms low-pass, wanders past 0.05 m/s over a still pad). The defaults
    are a plain law for the firmware PID, not a tuned one (the scenarios' ``baseline.crazyflie_pid``
    holds the baseline's tuned constants).

    The feedback term (``feedback_*``; off by default, in the bundled agent and in the baseline)
    moves the target against the drone's horizontal offset from the pad and its velocity relative
    to it, ``feedback_gain`` m per m and ``feedback_damping_s`` m per m/s, at most
    ``feedback_max_m`` per axis (:func:`tornadodrone.env.action.feedback_step`): a stiffer, damped
    outer loop around the firmware's position PID, which the force disturbance otherwise pushes
    about the pad (docs/controllers.md, "The feedback term").

    The ``residual_*`` fields shape the residual, not the law: its x and y parts are scaled by
    ``residual_xy_gain`` (measured on the bundled network: at a quarter of the full scale it lands
    seven of the ten table scenarios 0.3-1.2 cm closer than at the full scale, docs/agent.md); its
    z part keeps all of ``action_scale_m``.

    The turn gate (``residual_xy_turn_*``; off by default and in older files) scales the x
    and y residual once more, by how much the pad's estimated horizontal velocity changed within the
    last ``residual_xy_turn_window_s``: 0 at or below ``residual_xy_turn_still_mps``, 1 from
    ``residual_xy_turn_full_mps`` on. On a straight run the law's constant-velocity prediction is
    already right and the residual only adds spread; after a turn it is what lands the pad. It needs
    memory, so whoever maps actions keeps a :class:`tornadodrone.env.action.PadTurnMemory`.
    """

    lookahead_s: float = Field(0.3, ge=0, le=60, description="aim where the pad will be this far ahead")
    max_step_m: StepCap = 0.3
    max_step_speed_s: StepPerSpeed = 0.0
    max_step_speed_above_mps: SpeedFloor = 0.0
    approach_height_m: float = Field(0.35, gt=0, le=10, description="height above the pad top while closing in")
    descend_radius_m: float = Field(0.25, gt=0, le=10, description="descend only within this horizontal error")
    descend_radius_speed_s: RadiusPerSpeed = 0.0
    descend_radius_speed_above_mps: SpeedFloor = 0.0
    descend_lookahead_s: DescendLookahead = None
    descend_step_m: float = Field(0.15, gt=0, le=10, description="target this far below the drone while descending")
    final_height_m: float = Field(0.08, gt=0, le=10, description="below this height above the pad, push down")
    final_push_m: FinalPush = 0.05
    settle_speed_mps: SettleSpeed = None
    settle_still_below_mps: StillPadSpeed = 0.1
    feedback_gain: FeedbackGain = 0.0
    feedback_damping_s: FeedbackDamping = 0.0
    feedback_max_m: FeedbackMax = 0.025
    residual_xy_gain: float = Field(
        1.0, ge=0, le=1, description="the x and y residual's scale, as a fraction of action_scale_m"
    )
    residual_xy_turn_window_s: float = Field(
        0.0, ge=0, le=10, description="the turn gate's memory: how far back a change of pad velocity counts (0: off)"
    )
    residual_xy_turn_still_mps: float = Field(
        0.1, ge=0, le=100, description="a pad velocity change at or below this within the window: no x and y residual"
    )
    residual_xy_turn_full_mps: float = Field(
        0.2, ge=0, le=100, description="a pad velocity change from this on: all of the x and y residual"
    )

    @model_validator(mode="before")
    @classmethod
    def _drop_removed_fields(cls, data: Any) -> Any:
        """Read profiles, run folders and actor files that state a removed field at its no-op value."""
        if not isinstance(data, dict) or not REMOVED_GUIDANCE_FIELDS.keys() & data.keys():
            return data
        data = dict(data)
        for name, no_op in REMOVED_GUIDANCE_FIELDS.items():
            if name in data and data.pop(name) != no_op:
                raise ValueError(f"{name} is no longer part of the law (the still-pad gate, docs/agent.md); "
                                 f"only its no-op value {no_op} is read")  # fmt: skip
        return data

    @model_validator(mode="after")
    def _gate_rises(self) -> GuidanceConfig:
        if self.residual_xy_turn_full_mps < self.residual_xy_turn_still_mps:
            raise ValueError(f"residual_xy_turn_full_mps ({self.residual_xy_turn_full_mps}) must be at least "
                             f"residual_xy_turn_still_mps ({self.residual_xy_turn_still_mps})")  # fmt: skip
        return self


# Each controller's physics rate and rotor lag when a profile leaves them unset. The DSL PID runs
# at gym-pybullet-drones' cf2x rate with instant rotors; the firmware PID at its stabilizer's 1 kHz
# tick (stabilizer_types.h RATE_MAIN_LOOP) with a 0.13 s rotor lag: utiasDSL/drone-models fits
# 0.12-0.145 s for the cf2x (drone_models/data/params.toml), and replays of real flights
# (`tornado calibrate`) track height best near it (docs/world.md, "Motor lag").
CONTROLLER_PHYSICS_HZ = {"dsl": 240, "crazyflie-pid": 1000}
CONTROLLER_MOTOR_TAU_S = {"dsl": 0.0, "crazyflie-pid": 0.13}
_CONTROLLER_RATES_TEXT = ", ".join(f"{k} {v} Hz" for k, v in CONTROLLER_PHYSICS_HZ.items())


class EnvConfig(StrictModel):
    """The world and the landing task."""

    controller: Controller = Field(
        "dsl", description="onboard controller: dsl (gym-pybullet-drones' DSLPIDControl) | crazyflie-pid (firmware's)"
    )
    physics_hz: StrictInt | None = Field(
        None, gt=0, le=MAX_RATE_HZ,
        description=f"physics rate, 1-{MAX_RATE_HZ} Hz; unset: the controller's ({_CONTROLLER_RATES_TEXT})",
    )  # fmt: skip
    motor_tau_s: float | None = Field(
        None, ge=0, le=1, description="rotor-speed lag time constant (0-1 s, 0: none); unset: the controller's default"
    )
    policy_hz: StrictInt = Field(
        30, gt=0, le=MAX_RATE_HZ, description="agent decision rate (Hz), at most physics_hz (need not divide it)"
    )
    episode_s: float = Field(20.0, gt=0, le=MAX_DURATION_S, description="episode length (0-3600 s)")
    action_scale_m: float = Field(
        0.1, gt=0, le=1, description="[m] target offset per unit action (0 < scale <= 1 m); see action_mode"
    )
    action_mode: ActionMode = Field(
        "offset",
        description="offset: target = measured position + scale * action | residual: target = the guidance "
        "law's target (env.guidance) + scale * action",
    )
    guidance: GuidanceConfig = GuidanceConfig()
    arena_m: tuple[float, float, float] = Field(
        (3.0, 3.0, 3.0), description="|x|, |y| and z bounds, each 0-100 m"
    )
    pad: PadConfig = PadConfig()
    wind: WindConfig = WindConfig()
    start: StartConfig = StartConfig()
    landing: LandingConfig = LandingConfig()
    observation: ObservationConfig = ObservationConfig()
    reward: RewardConfig = RewardConfig()
    realism: RealismConfig = Field(
        RealismConfig(),
        description="a realism's name (profiles/realism/: ideal, calibrated), or its fields; "
        "'base: NAME' starts the fields from that realism",
    )

    @field_validator("realism", mode="before")
    @classmethod
    def _named_realism(cls, value: Any) -> Any:
        return expand_realism(value)

    @model_validator(mode="after")
    def _rates(self) -> EnvConfig:
        # An unset rate or lag is the controller's; it stays unset (model_fields_set), so that
        # :func:`with_controller` gives another controller its own rate unless the profile pins one.
        if self.physics_hz is None:
            object.__setattr__(self, "physics_hz", CONTROLLER_PHYSICS_HZ[self.controller])
        if self.motor_tau_s is None:
            object.__setattr__(self, "motor_tau_s", CONTROLLER_MOTOR_TAU_S[self.controller])
        if self.controller == "crazyflie-pid" and (self.physics_hz < 1000 or self.physics_hz % 500):
            raise ValueError(
                f"controller crazyflie-pid needs physics_hz a multiple of 500 and >= 1000 (its 500 Hz and 100 Hz "
                f"loops run on whole ticks), got {self.physics_hz}"
            )
        if self.policy_hz > self.physics_hz:
            raise ValueError(f"policy_hz ({self.policy_hz}) must be at most physics_hz ({self.physics_hz})")
        if not all(0 < a <= MAX_DISTANCE_M for a in self.arena_m):
            raise ValueError(f"arena_m: each bound must be in (0, {MAX_DISTANCE_M:g}] m, got {list(self.arena_m)}")
        return self

    @property
    def substeps(self) -> int:
        """Physics steps per policy step when ``policy_hz`` divides ``physics_hz`` (else the shorter of two)."""
        return self.physics_hz // self.policy_hz

    def ticks_per_step(self, k: np.ndarray) -> np.ndarray:
        """Physics steps of policy step ``k`` (int array): ``floor((k+1)P/p) - floor(kP/p)``.

        ``P/p`` physics steps per policy step on average, exactly, when ``p`` does not divide ``P``
        (33 or 34 at 1000 Hz / 30 Hz); ``P/p`` every step when it does.
        """
        P, p = self.physics_hz, self.policy_hz
        k = np.asarray(k, dtype=np.int64)
        return (k + 1) * P // p - k * P // p

    @property
    def max_policy_steps(self) -> int:
        return int(round(self.episode_s * self.policy_hz))


class BaselineTuning(StrictModel):
    """Baseline constants tuned for one onboard controller (a grid on a tuning seed); unset: the section's."""

    lookahead_s: float | None = Field(None, ge=0, le=60)
    max_step_m: StepCap | None = None
    max_step_speed_s: StepPerSpeed | None = None
    max_step_speed_above_mps: SpeedFloor | None = None
    descend_radius_m: float | None = Field(None, gt=0, le=10)
    descend_radius_speed_s: RadiusPerSpeed | None = None
    descend_radius_speed_above_mps: SpeedFloor | None = None
    descend_lookahead_s: DescendLookahead = None
    descend_step_m: float | None = Field(None, gt=0, le=10)
    final_push_m: FinalPush | None = None
    settle_speed_mps: SettleSpeed = None
    settle_still_below_mps: StillPadSpeed | None = None
    feedback_gain: FeedbackGain | None = None
    feedback_damping_s: FeedbackDamping | None = None
    feedback_max_m: FeedbackMax | None = None


class BaselineConfig(StrictModel):
    """The EKF + PID baseline: a constant-velocity Kalman filter on the pad, the PID flies over it."""

    accel_noise_mps2: float = Field(1.0, gt=0, le=1000, description="KF process noise: white acceleration sigma")
    meas_noise_m: float = Field(0.002, gt=0, le=10, description="KF measurement sigma of mocap positions")
    lookahead_s: float = Field(0.4, ge=0, le=60, description="aim where the filter predicts the pad will be")
    max_step_m: StepCap = Field(0.3, description="target at most this far from the drone (keeps tilt sane)")
    max_step_speed_s: StepPerSpeed = 0.0
    max_step_speed_above_mps: SpeedFloor = 0.0
    approach_height_m: float = Field(0.35, gt=0, le=10, description="height above the pad top while closing in")
    descend_radius_m: float = Field(0.2, gt=0, le=10, description="descend only within this horizontal error")
    descend_radius_speed_s: RadiusPerSpeed = 0.0
    descend_radius_speed_above_mps: SpeedFloor = 0.0
    descend_lookahead_s: DescendLookahead = None
    descend_step_m: float = Field(0.25, gt=0, le=10, description="target this far below the drone while descending")
    final_height_m: float = Field(0.08, gt=0, le=10, description="below this height above the pad, push down to land")
    final_push_m: FinalPush = 0.05
    settle_speed_mps: SettleSpeed = None
    settle_still_below_mps: StillPadSpeed = 0.1
    feedback_gain: FeedbackGain = 0.0
    feedback_damping_s: FeedbackDamping = 0.0
    feedback_max_m: FeedbackMax = 0.025
    crazyflie_pid: BaselineTuning | None = Field(
        None, description="constants tuned for env.controller crazyflie-pid; they replace the ones above there"
    )


class CurriculumConfig(StartConfig):
    """Training episodes start here first, and from ``env.start`` once ``full_at`` of the steps are done.

    Each bound of the start ranges moves in a straight line with the step count, from this
    section's to ``env.start``'s; evaluations always start from ``env.start``.
    """

    full_at: float = Field(0.5, gt=0, le=1, description="fraction of the run's steps (train.steps, or train "
                           "--steps) after which episodes start from env.start")


class TrainConfig(StrictModel):
    """TD3 (stable-baselines3) on the batched VecEnv."""

    steps: StrictInt = Field(1_000_000, gt=0, le=MAX_TRAIN_STEPS, description="environment steps (all envs)")
    n_envs: StrictInt = Field(32, gt=0, le=4096, description="episodes stepped together in one World (1-4096)")
    net_arch: list[Annotated[StrictInt, Field(gt=0, le=4096)]] = Field(
        [256, 256], min_length=1, max_length=16, description="hidden layers of actor and critics (1-16 of 1-4096)"
    )
    learning_rate: float = Field(1e-3, gt=0, le=1)
    buffer_size: StrictInt = Field(1_000_000, gt=0, le=10_000_000, description="replay transitions (<= 1e7: memory)")
    batch_size: StrictInt = Field(256, gt=0, le=1_000_000)
    learning_starts: StrictInt = Field(
        10_000, ge=0, le=MAX_TRAIN_STEPS, description="env steps of random actions before learning"
    )
    gamma: float = Field(0.99, gt=0, le=1)
    tau: float = Field(0.005, gt=0, le=1)
    gradient_steps: StrictInt = Field(8, gt=0, le=1000, description="gradient steps per VecEnv step (of n_envs)")
    policy_delay: StrictInt = Field(2, gt=0, le=1000)
    action_noise: float = Field(0.1, ge=0, le=10, description="sigma of Gaussian exploration noise")
    fused_adam: bool = Field(True, description="torch's fused Adam (~20 % faster updates on CPU)")
    zero_init_actor: bool = Field(
        False, description="start the actor at action 0 (last layer zeroed): in residual mode, the guidance law"
    )
    curriculum: CurriculumConfig | None = Field(
        None, description="start the training episodes closer to the pad first (unset: from env.start throughout)"
    )
    torch_threads: StrictInt = Field(1, gt=0, le=1024, description="1 keeps the other core for the env and evaluation")
    eval_every_steps: StrictInt = Field(50_000, gt=0, le=MAX_TRAIN_STEPS)
    eval_episodes: StrictInt = Field(40, gt=0, le=MAX_EPISODES)
    eval_scenarios: list[str] = Field(
        ["lmpl", "cmpl", "ctl", "lmpl-wd-8500"],
        min_length=1,
        max_length=64,
        description="scenarios whose mean success picks the best actor",
    )
    checkpoint_every_s: float = Field(180.0, gt=0, le=1e6, description="wall time between resumable checkpoints")
    final_eval_episodes: StrictInt = Field(
        500, ge=0, le=MAX_EPISODES, description="episodes per table scenario flown by the chosen actor after training "
        "(evaluation seed 101; 0: none)"
    )


class EvaluationConfig(StrictModel):
    """How a scenario is evaluated."""

    episodes: StrictInt = Field(100, gt=0, le=MAX_EPISODES, description=f"episodes per scenario, 1-{MAX_EPISODES}")
    seed: Seed = 1
    trace_every: StrictInt = Field(1, gt=0, le=1_000_000, description="keep every k-th policy step in traces.npz")


OptionalDuration = Annotated[float | None, Field(ge=0, le=1e6)]


class FaultsConfig(StrictModel):
    """Faults the Crazyflie emulator injects (seconds after it starts; null = never)."""

    silent_after_s: OptionalDuration = Field(None, description="stop answering: the link goes silent")
    close_after_s: OptionalDuration = Field(None, description="close the UDP port (0 = closed from the start)")
    low_battery: bool = Field(False, description="report 3.6 V")
    drop_prob: float = Field(0.0, ge=0, lt=1, description="drop this fraction of incoming packets")
    mocap_pause_after_s: OptionalDuration = Field(None, description="the mocap (sim or VRPN feeder) stops sending")
    mocap_omit_pad: bool = Field(False, description="the VRPN feeder never publishes the pad body")
    mocap_freeze_after_s: OptionalDuration = Field(
        None, description="the VRPN feeder goes on publishing the poses it had then (a frozen tracker)"
    )


class EmulatorConfig(StrictModel):
    """Dry run: an emulated Crazyflie on the flight URI flying a scenario's world."""

    scenario: str = Field(
        "spl", max_length=1000, description="scenario id or .yaml whose env (pad motion, wind) the drone flies in"
    )
    seed: Seed = Field(0, description="episode seed of the emulated world")
    drone_start_m: tuple[Coordinate, Coordinate] = Field((-0.8, 0.0), description="where the drone sits first")
    faults: FaultsConfig = FaultsConfig()


MocapType = Literal["sim", "vrpn", "vicon", "optitrack", "qualisys"]
DRY_RUN_MOCAP = ("sim", "vrpn")  # what a dry run's emulator can feed; the others need a real system
ShortText = Annotated[str, Field(min_length=1, max_length=200, pattern=r"^[^\x00-\x1f\x7f]+$")]


class MocapConfig(StrictModel):
    """Where poses come from. ``sim`` reads the emulator's world; the others go through the
    ``motioncapture`` package (``vrpn``: host ``HOST:3883``; ``vicon``/``optitrack``/``qualisys``: ``HOST``).
    In a dry run with ``vrpn``, our VRPN server publishes the emulated drone and pad on the host's port."""

    type: MocapType = Field("sim", description="sim | vrpn | vicon | optitrack | qualisys")
    host: ShortText = Field("127.0.0.1:3883", description="motion-capture server (not used by sim)")
    drone_body: ShortText = Field("cf", description="rigid-body name of the Crazyflie")
    pad_body: ShortText = Field("pad", description="rigid-body name of the landing pad")
    connect_timeout_s: float = Field(3.0, gt=0, le=600, description="both bodies must be in the stream within this")
    noise_m: float = Field(0.001, ge=0, le=1, description="dry runs: sigma of position noise on the emulated poses")
    rate_hz: float = Field(100.0, gt=0, le=MAX_RATE_HZ, description="mocap frame rate (Hz)")

    @model_validator(mode="after")
    def _two_bodies(self) -> MocapConfig:
        if self.drone_body == self.pad_body:  # the drone would take itself for the pad and land where it is
            raise ValueError(f"drone_body and pad_body both name {self.drone_body!r}: the drone and the pad are "
                             "two rigid bodies")  # fmt: skip
        return self


MAX_CELL_V = 5.0  # a one-cell LiPo charges to 4.2 V (4.35 V a high-voltage cell); more is not volts
Volts = Annotated[float, Field(ge=0, le=MAX_CELL_V, description="LiPo cell voltage, 0-5 V")]


class SafetyConfig(StrictModel):
    """Limits the flight supervisor enforces; each response is documented in README (fly)."""

    connect_timeout_s: float = Field(5.0, gt=0, le=600, description="cflib's open_link has no deadline; ours")
    mocap_stale_s: float = Field(0.1, gt=0, le=10, description="no fresh mocap frame for this long: hold, then land")
    hold_before_land_s: float = Field(0.5, ge=0, le=10, description="how long to hold on stale mocap before landing")
    link_silent_s: float = Field(0.3, gt=0, le=10, description="no log packet for this long: abort")
    tilt_limit_deg: float = Field(45.0, gt=0, le=180, description="beyond this: stop the motors")
    battery_warn_v: Volts = 3.8
    battery_critical_v: Volts = Field(3.7, description="below this before take-off: refuse to fly (0-5 V)")
    max_flight_s: float = Field(40.0, gt=0, le=MAX_DURATION_S, description="agent phase longer than this: land")

    @model_validator(mode="after")
    def _warn_before_critical(self) -> SafetyConfig:
        if self.battery_critical_v > self.battery_warn_v:  # a warning that could never come first
            raise ValueError(f"battery_critical_v ({self.battery_critical_v}) must be at most battery_warn_v "
                             f"({self.battery_warn_v})")  # fmt: skip
        return self


class FlightConfig(StrictModel):
    """A real (or dry-run) flight: link, mocap, arena, rates, limits, policy."""

    uri: ShortText = Field("udp://127.0.0.1:19850", description="radio://0/80/2M/E7E7E7E7E7 for a real Crazyflie")
    policy: str | None = Field(None, max_length=4096, description="actor file; null = the bundled agent")
    mocap: MocapConfig = MocapConfig()
    arena_min_m: tuple[Coordinate, Coordinate, Coordinate] = Field(
        (-2.5, -2.5, -0.1), description="geofence corner (m, each -100-100), below arena_max_m on every axis"
    )
    arena_max_m: tuple[Coordinate, Coordinate, Coordinate] = Field(
        (2.5, 2.5, 2.5), description="geofence corner (m); its z must be above start_height_m"
    )
    start_height_m: float = Field(
        1.2, gt=0, le=MAX_DISTANCE_M, description="take-off height (absolute z) before the agent takes over"
    )
    takeoff_s: float = Field(2.0, gt=0, le=60, description="duration of the take-off (0-60 s)")
    setpoint_hz: float = Field(100.0, ge=100, le=1000, description="position setpoints are re-sent at this rate")
    touchdown_height_m: float = Field(
        0.02, gt=0, le=0.1, description="drone centre this close above the pad top: touchdown, the motors stop (a "
        "resting cf2x: 0.0125; at most 0.1 m, for above it the motors would stop in the air)"
    )
    land_s: float = Field(2.0, gt=0, le=60, description="duration of the high-level landing (0-60 s)")
    safety: SafetyConfig = SafetyConfig()
    emulator: EmulatorConfig | None = Field(None, description="present: fly an emulated Crazyflie on `uri` (dry run)")
    controller: Literal["crazyflie-pid", "dsl"] = Field(
        "crazyflie-pid",
        description="onboard controller: crazyflie-pid (the firmware's controllerPid; a real flight selects it with "
        "the param stabilizer.controller = 1) or dsl (gym-pybullet-drones' PID: only the emulator flies it)",
    )

    @model_validator(mode="after")
    def _controller_exists(self) -> FlightConfig:
        if self.controller == "dsl" and self.emulator is None:
            raise ValueError("controller dsl exists only in the emulator; a real Crazyflie flies crazyflie-pid")
        return self

    @model_validator(mode="after")
    def _mocap_source(self) -> FlightConfig:
        if self.mocap.type == "sim" and self.emulator is None:
            raise ValueError("mocap.type sim reads the emulator's world: add an emulator block (dry run)")
        if self.emulator is not None and self.mocap.type not in DRY_RUN_MOCAP:
            raise ValueError(f"a dry run can publish its poses over vrpn only, not {self.mocap.type}")
        if self.emulator is not None and self.mocap.type == "vrpn" and self.mocap.noise_m == 0:
            raise ValueError("a VRPN dry run needs mocap.noise_m above 0: a tracker's poses carry noise, and the "
                             "flight takes a pose repeated bit for bit for a frozen tracker")  # fmt: skip
        faults = None if self.emulator is None else self.emulator.faults
        if faults is not None and self.mocap.type != "vrpn" and (faults.mocap_omit_pad or faults.mocap_freeze_after_s):
            raise ValueError("emulator.faults.mocap_omit_pad and mocap_freeze_after_s are the VRPN feeder's faults: "
                             f"set mocap.type vrpn (it is {self.mocap.type})")  # fmt: skip
        period_s = 1.0 / self.mocap.rate_hz
        if self.emulator is not None and self.safety.mocap_stale_s <= period_s:  # each gap between frames: a hold
            raise ValueError(f"safety.mocap_stale_s ({self.safety.mocap_stale_s} s) must be longer than the mocap's "
                             f"frame period ({period_s:.3g} s at mocap.rate_hz {self.mocap.rate_hz:g})")  # fmt: skip
        return self

    @model_validator(mode="after")
    def _fence(self) -> FlightConfig:
        lo, hi = self.arena_min_m, self.arena_max_m
        if not all(a < b for a, b in zip(lo, hi, strict=True)):
            raise ValueError(f"arena_min_m {list(lo)} must be below arena_max_m {list(hi)} on every axis")
        if not lo[2] < self.start_height_m < hi[2]:
            raise ValueError(f"start_height_m {self.start_height_m} must lie inside the fence's z ({lo[2]}, {hi[2]})")
        return self


class EmulateVrpnConfig(StrictModel):
    """``tornado emulate --vrpn``: publish the emulated drone and pad over VRPN."""

    enabled: bool = Field(False, description="publish drone and pad poses over VRPN")
    port: int = Field(3883, gt=0, lt=65536, description="VRPN server port")
    drone_body: ShortText = Field("cf", description="tracker name of the drone")
    pad_body: ShortText = Field("pad", description="tracker name of the pad")
    rate_hz: float = Field(100.0, gt=0, le=MAX_RATE_HZ, description="pose rate")
    noise_m: Distance = Field(0.001, description="position noise sigma")

    @model_validator(mode="after")
    def _noisy(self) -> EmulateVrpnConfig:
        if self.enabled and self.noise_m == 0:
            raise ValueError("noise_m must be above 0 with VRPN on: the drone at rest would repeat its pose bit for "
                             "bit, which tornado fly takes for a frozen tracker")  # fmt: skip
        return self


class EmulateConfig(StrictModel):
    """``tornado emulate``: one emulated Crazyflie that unmodified cflib programs fly."""

    host: ShortText = Field("127.0.0.1", description="address the UDP link listens on")
    port: int = Field(19850, ge=0, lt=65536, description="UDP port (0: any free port)")
    scenario: str = Field("lmpl", max_length=1000, description="scenario id or .yaml whose world the drone flies in")
    seed: Seed = Field(0, description="episode seed of the world")
    drone_start_m: tuple[Coordinate, Coordinate] = Field((-0.8, 0.0), description="where the drone rests first")
    controller: Literal["crazyflie-pid", "dsl"] = Field(
        "crazyflie-pid", description="onboard controller: crazyflie-pid (the firmware's PID cascade) or dsl"
    )
    decks: tuple[ShortText, ...] = Field(
        ("bcFlow2", "bcMultiranger", "bcLedRing", "bcColorLedTop", "bcLighthouse4"),
        description="deck drivers reported present (deck.<name> = 1): by default those bitcraze's examples look for",
    )
    pad: bool = Field(
        False, description="fly the scenario's pad; false: a 2 cm tile at rest stands in for it, so the floor is clear"
    )
    auto_arm: bool = Field(True, description="armed from power-on, as a Crazyflie 2.x (else arm through cflib)")
    arena_m: tuple[PositiveDistance, PositiveDistance, PositiveDistance] = Field(
        (10.0, 10.0, 5.0), description="setpoints beyond +-x, +-y [m] or above z [m] are clipped, with a console line"
    )
    room_m: tuple[PositiveDistance, PositiveDistance, PositiveDistance] | None = Field(
        (5.0, 5.0, 2.5),
        description="a room round the origin, width x, depth y, height z [m], whose walls the multi-ranger deck "
        "measures (seen, not felt); null: open space, nothing in reach",
    )
    status_period_s: float = Field(1.0, gt=0, le=MAX_DURATION_S, description="how often the status line is printed")
    vrpn: EmulateVrpnConfig = EmulateVrpnConfig()

    @model_validator(mode="after")
    def _start_in_the_room(self) -> EmulateConfig:
        (x, y), room = self.drone_start_m, self.room_m
        if room is not None and not (abs(x) < room[0] / 2 and abs(y) < room[1] / 2):
            raise ValueError(f"drone_start_m {list(self.drone_start_m)} must lie inside room_m {list(self.room_m)}")
        return self


class Profile(StrictModel):
    """A whole profile file. Sections other than ``env`` are read by their commands; an unknown key fails."""

    name: Name = "unnamed"
    seed: Seed = 0
    env: EnvConfig = EnvConfig()
    evaluation: EvaluationConfig = EvaluationConfig()
    baseline: BaselineConfig = BaselineConfig()
    train: TrainConfig = TrainConfig()
    flight: FlightConfig | None = None
    emulate: EmulateConfig | None = None

    @model_validator(mode="after")
    def _baseline_for_controller(self) -> Profile:
        # The baseline flies its crazyflie-pid tuning under that controller, the section's own under dsl.
        # What the profile set stays as it was (model_fields_set), so with_controller resolves afresh.
        tuned = self.baseline.crazyflie_pid
        if self.env.controller == "crazyflie-pid" and tuned is not None:
            merged = self.baseline.model_copy(update=tuned.model_dump(exclude_none=True))
            object.__setattr__(merged, "__pydantic_fields_set__", set(self.baseline.model_fields_set))
            object.__setattr__(self, "baseline", merged)
        return self


MAX_PROFILE_BYTES = 1 << 20  # a profile is a few kB; a larger file is not one
MAX_YAML_DEPTH = 32  # a profile nests 5 levels; deeper YAML is refused before it can exhaust the stack


class _YamlRefused(yaml.YAMLError):
    """YAML that parses but that a profile must not contain (an alias, deep nesting)."""

    def __init__(self, problem: str, mark: yaml.Mark | None) -> None:
        super().__init__(problem)
        self.problem, self.problem_mark = problem, mark


_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml's C parser when PyYAML has it: ~50x faster


def _check_events(text: str) -> None:
    """Refuse aliases, duplicate keys and deep nesting from the event stream, before anything is composed.

    Aliases are refused outright (a profile never needs them), which rules out alias bombs
    ("billion laughs"); nesting is capped at :data:`MAX_YAML_DEPTH` collections. Events are a
    flat stream, so neither check recurses however deep the input.
    """
    # One entry per open collection: None for a sequence; for a mapping, [keys seen, next is a key].
    open_: list[list | None] = []
    for event in yaml.parse(text, Loader=_LOADER):
        if isinstance(event, yaml.AliasEvent):
            raise _YamlRefused("YAML aliases (*name) are not allowed in a profile", event.start_mark)
        if isinstance(event, yaml.MappingStartEvent) and event.tag == "tag:yaml.org,2002:set":
            raise _YamlRefused("YAML sets (!!set) are not allowed in a profile: they keep no order; write a list",
                               event.start_mark)  # fmt: skip
        top = open_[-1] if open_ else None
        if isinstance(event, yaml.ScalarEvent | yaml.MappingStartEvent | yaml.SequenceStartEvent) and top is not None:
            keys, is_key = top
            if is_key and isinstance(event, yaml.ScalarEvent):
                if event.value == "<<" and event.implicit[0]:  # a plain << merges a mapping past the duplicate check
                    raise _YamlRefused("YAML merge keys (<<) are not allowed in a profile", event.start_mark)
                if event.value in keys:  # PyYAML would keep the last silently; a profile means one of them
                    raise _YamlRefused(f"duplicate key {_one_line(event.value, 40)!r}", event.start_mark)
                keys.add(event.value)
            top[1] = not is_key
        if isinstance(event, yaml.MappingStartEvent | yaml.SequenceStartEvent):
            open_.append([set(), True] if isinstance(event, yaml.MappingStartEvent) else None)
            if len(open_) > MAX_YAML_DEPTH:
                raise _YamlRefused(f"nested deeper than {MAX_YAML_DEPTH} levels", event.start_mark)
        elif isinstance(event, yaml.MappingEndEvent | yaml.SequenceEndEvent):
            open_.pop()


def _one_line(text: str, limit: int = 120) -> str:
    """``text`` with control characters replaced and cut to ``limit`` characters (messages stay one line)."""
    clean = "".join(c if c.isprintable() else "?" for c in text)
    return clean if len(clean) <= limit else clean[: limit - 3] + "..."


def field_path(loc: tuple[Any, ...]) -> str:
    """A pydantic error location as a dotted field path, on one line (``(top level)`` when empty)."""
    path = ".".join(str(p) for p in loc if not str(p).startswith("function-")) or "(top level)"
    return _one_line(path, 160)


_Model = TypeVar("_Model", bound=BaseModel)


def with_law_changes(law: _Model, changes: dict[str, object], what: str,
                     exclude: frozenset[str] = frozenset()) -> _Model:  # fmt: skip
    """``law`` (a guidance law's constants) with some fields changed, validated afresh (``--guidance``).

    ``what`` names the kind of field in errors (``guidance``, ``baseline``); ``exclude`` lists fields
    that cannot be changed and are left out of the copy (the baseline's per-controller tuning,
    already applied). Raises ValueError, one line naming the field, for an unknown field or a bad value.
    """
    known = [name for name in type(law).model_fields if name not in exclude]
    unknown = sorted(set(changes) - set(known))
    if unknown:
        raise ValueError(f"--guidance {unknown[0]}: not a {what} field (known: {', '.join(known)})")
    try:
        return type(law).model_validate({**law.model_dump(exclude=set(exclude)), **changes})
    except ValidationError as exc:
        err = exc.errors()[0]
        where = field_path(err["loc"]) if err["loc"] else ", ".join(changes)  # a whole-law check names the changes
        raise ValueError(f"--guidance {where}: {err['msg']}") from None


def parse_profile(data: Any, source: str = "<profile>") -> Profile:
    """Validate a mapping (as read from YAML) into a :class:`Profile`; raise :class:`ProfileError`."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ProfileError(f"{source}: expected a mapping at the top level, got {type(data).__name__}")
    try:
        return Profile.model_validate(data)
    except ValidationError as exc:
        raise ProfileError(f"{source}: {validation_problem(exc)}") from None
    except RecursionError:
        raise ProfileError(f"{source}: nested too deeply") from None


def validation_problem(exc: ValidationError) -> str:
    """A validation error's first problem on one line, ``field.path: what is wrong``, as profile errors say it."""
    err = exc.errors()[0]
    if err["type"] == "extra_forbidden":
        msg = "unknown field (a typo?)"
    else:
        msg = _one_line(err["msg"].removeprefix("Value error, "), 300) + _what_yaml_read(err)
    return f"{field_path(err['loc'])}: {msg}"


def _what_yaml_read(err: dict) -> str:
    """For a wrongly typed scalar, what YAML made of it: `` (got 'x')``, with a hint where YAML 1.1 surprises
    (an unquoted no/off is false, 1e3 is text); else ''."""
    value = err.get("input")
    if not err["type"].endswith(("_type", "_parsing")) or not isinstance(value, str | int | float | bool):
        return ""
    got = f" (got {value!r}"[:60]
    if isinstance(value, bool) and err["type"].startswith("string"):
        return got + ": YAML reads an unquoted yes/no/on/off as true/false; quote it)"
    if isinstance(value, str) and re.fullmatch(r"[-+]?[0-9.]+[eE][-+]?[0-9]+", value.strip()):
        return got + ": YAML reads an exponent as a number only with a dot and a sign, 1.0e+3; or write 1000)"
    return got + ")"


def parse_yaml_text(text: str, source: str = "<profile>") -> Any:
    """Parse YAML ``text`` (no aliases, no duplicate keys, no tags beyond YAML's own, at most 32 levels).

    Raises :class:`ProfileError` naming the line.
    """
    if len(text) > MAX_PROFILE_BYTES:
        raise ProfileError(f"{source}: larger than {MAX_PROFILE_BYTES >> 10} KiB: not a profile")
    try:
        _check_events(text)
        return yaml.load(text, Loader=_LOADER)  # safe: no !!python tags
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        problem = getattr(exc, "problem", None)
        why = f": {_one_line(problem)}" if problem else ""
        raise ProfileError(f"{source}: not valid YAML{where}{why}") from None
    except RecursionError:
        raise ProfileError(f"{source}: not valid YAML: nested too deeply") from None
    except ValueError as exc:  # Python refuses to convert an integer of over 4300 digits
        why = "a number of more digits than Python converts" if "digits" in str(exc) else _one_line(str(exc), 80)
        raise ProfileError(f"{source}: not valid YAML: {why}") from None


def parse_profile_text(text: str, source: str = "<profile>") -> Profile:
    """Parse YAML ``text`` (no aliases, no tags beyond YAML's own, at most 32 levels) into a Profile."""
    return parse_profile(parse_yaml_text(text, source), source)


SCENARIOS = ("spl", "lmpl", "cmpl", "ctl", "spl-wd-4500", "spl-wd-8500", "lmpl-wd-4500", "lmpl-wd-8500")
# The results table's: the paper's eight and the two chases, where a pad first runs straight away.
TABLE_SCENARIOS = (*SCENARIOS, "chase", "chase-wd-8500")
# Conditions no training profile draws (faster pads, abrupt stops, longer delays, lost mocap frames, a
# payload, stronger wind), each a copy of the paper scenario it is compared with (UNSEEN_NEAREST).
UNSEEN_SCENARIOS = ("lmpl-fast", "lmpl-stop", "lmpl-delay", "lmpl-dropout", "spl-heavy", "spl-wd-11000")
UNSEEN_NEAREST = {"lmpl-fast": "lmpl", "lmpl-stop": "lmpl", "lmpl-delay": "lmpl", "lmpl-dropout": "lmpl",
                  "spl-heavy": "spl", "spl-wd-11000": "spl-wd-8500"}  # fmt: skip
PROFILE_KINDS = ("scenarios", "train", "flight")

ProfilePath = Path | Traversable  # a file on disk, or one shipped inside the package


def realism_names() -> list[str]:
    """The named realisms: ``profiles/realism/*.yaml`` in ``./profiles`` and in the package."""
    return _known_ids("realism")


def _realism_file(name: str) -> ProfilePath:
    for d in profile_dirs():  # first match wins, as for every profile id
        for suffix in (".yaml", ".yml"):
            path = d / "realism" / f"{name}{suffix}"
            if path.is_file():
                return path
    raise ValueError(f"no such realism {name!r} (known: {', '.join(realism_names())})")


def expand_realism(value: Any) -> Any:
    """A realism given by name (``"calibrated"``) or as ``{base: NAME, ...fields}``: its full field mapping.

    Anything else is returned as it is, for the model to validate.
    """
    base, extra = None, {}
    if isinstance(value, str):
        base = value
    elif isinstance(value, dict) and "base" in value:
        extra = {k: v for k, v in value.items() if k != "base"}
        base = value["base"]
        if not isinstance(base, str):
            raise ValueError(f"base: a realism's name, got {type(base).__name__}")
    else:
        return value
    if base not in realism_names():
        raise ValueError(f"no such realism {base!r} (known: {', '.join(realism_names())})")
    fields = parse_yaml_text(_realism_file(base).read_text(), f"realism/{base}.yaml")
    if not isinstance(fields, dict):
        raise ValueError(f"realism/{base}.yaml: not a mapping")
    return {"name": base, **fields, **extra}


def bundled_profiles() -> Traversable:
    """The profiles shipped with the package (``tornadodrone/profiles_data``, the repository's ``profiles/``)."""
    return resources.files("tornadodrone") / "profiles_data"


def profile_dirs() -> list[ProfilePath]:
    """Where profile ids are looked up, first match wins: ``./profiles`` (read now, not at import), then the package."""
    return [Path.cwd() / "profiles", bundled_profiles()]


def _known_ids(kind: str) -> list[str]:
    names: set[str] = set()
    for d in profile_dirs():
        folder = d / kind if kind else d
        if folder.is_dir():
            names |= {f.name.rsplit(".", 1)[0] for f in folder.iterdir() if f.name.endswith((".yaml", ".yml"))}
    return sorted(names)


def resolve_profile(name: str | Path, kind: str = "") -> ProfilePath:
    """The profile file for ``name``: an existing ``.yaml`` path, or an id.

    An id is looked up as ``<dir>/<kind>/<id>.yaml`` in each of :func:`profile_dirs`, so
    ``resolve_profile("tornado", "train")`` finds ``./profiles/train/tornado.yaml`` if there is
    one, else the packaged copy. With ``kind=""`` the id may carry its folder (``scenarios/lmpl``,
    ``default``). Raises :class:`ProfileError` naming the id and the known ones.
    """
    path = Path(name)
    if path.suffix in (".yaml", ".yml") or path.is_file() or path.is_symlink():
        if not path.is_file():  # a pipe or a device would block the read
            raise ProfileError(f"{path}: {why_not_a_file(path, 'no such profile file')}")
        return path
    for d in profile_dirs():
        candidate = (d / kind if kind else d) / f"{name}.yaml"
        if candidate.is_file():
            return candidate
    where = f"{kind} " if kind else ""
    known = ", ".join(_known_ids(kind)) if kind else "default, scenarios/<id>, train/<id>, flight/<id>"
    raise ProfileError(f"{name}: no such {where}profile (known: {known}; or a .yaml path)")


def resolve_scenarios(name: str) -> list[ProfilePath]:
    """Scenario profile files for ``name``: a path, a scenario id (``lmpl``), ``all``, ``table`` or ``unseen``."""
    names = {"all": SCENARIOS, "table": TABLE_SCENARIOS, "unseen": UNSEEN_SCENARIOS}.get(name, (name,))
    paths = []
    for item in names:
        try:
            paths.append(resolve_profile(item, "scenarios"))
        except ProfileError:
            if Path(item).suffix in (".yaml", ".yml"):
                raise  # a path: its own reason (missing, not a regular file)
            known = ", ".join(dict.fromkeys([*SCENARIOS, *_known_ids("scenarios")]))  # the paper's first, then chase...
            raise ProfileError(f"{item}: no such scenario (known: {known}; all: the paper's eight; table: those and "
                               "the two chases; unseen: six conditions no training draws; or a .yaml path)") from None
    return paths


def resolve_one_scenario(name: str, field: str) -> ProfilePath:
    """The one scenario profile file ``name`` names (a world to fly); :class:`ProfileError` naming ``field`` for
    ``all``, ``table`` or ``unseen``, and :func:`resolve_scenarios`' own for an unknown one."""
    paths = resolve_scenarios(name)
    if len(paths) != 1:
        raise ProfileError(f"{field}: one scenario, not {name!r}")
    return paths[0]


def read_yaml_file(path: str | ProfilePath, what: str = "profile") -> Any:
    """Read a YAML file the way a profile is read (UTF-8, at most 1 MiB, no aliases, at most 32 levels).

    An empty file (or one of comments only) is refused: a profile that sets nothing is one that lost
    its contents, not a request for every default.
    """
    path = Path(path) if isinstance(path, str) else path
    if path.exists() and not path.is_file():  # a pipe or a device would block the read
        raise ProfileError(f"{path}: not a regular file")
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_PROFILE_BYTES + 1)
    except OSError as exc:
        raise ProfileError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    if len(raw) > MAX_PROFILE_BYTES:
        raise ProfileError(f"{path}: larger than {MAX_PROFILE_BYTES >> 10} KiB: not a {what}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProfileError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    data = parse_yaml_text(text, str(path))
    if data is None:
        raise ProfileError(f"{path}: empty {what} (no settings in it)")
    return data


def load_profile(path: str | ProfilePath) -> Profile:
    """Read and validate a YAML profile (UTF-8, at most 1 MiB): a path, or a shipped file (:func:`resolve_profile`)."""
    return parse_profile(read_yaml_file(path), str(path))


def with_controller(profile: Profile, controller: str, source: str = "--controller") -> Profile:
    """``profile`` flying ``controller``; its physics rate and motor lag become that controller's unless pinned.

    The profile is validated afresh from the fields it set, so an unset ``physics_hz`` /
    ``motor_tau_s`` resolves for the new controller (``dsl``: 240 Hz, no lag). Raises
    :class:`ProfileError` (one line) for an unknown controller or a pinned rate it cannot run at.
    """
    data = profile.model_dump(mode="json", exclude_unset=True)
    data.setdefault("env", {})["controller"] = controller
    return parse_profile(data, f"{source} {controller}")


def dump_profile(profile: Profile, path: str | Path) -> None:
    """Write the resolved profile (every default filled in) as YAML, through a temporary file renamed over
    ``path``, so that a full disk never leaves a cut profile that still reads as a valid, different one.

    Raises:
        BadInputError: an unwritable path (exit 2).
        OSError: naming ``path``, for a full disk or a file-size limit (the CLI's exit 74).
    """
    text = yaml.safe_dump(profile.model_dump(mode="json"), sort_keys=False)
    refuse_special_file(path)
    path = Path(path)
    if path.is_symlink():  # write where the link points, as a plain write would (a loop: one line, from the CLI)
        path = path.resolve()
    if path.is_dir():
        raise BadInputError(f"{path}: cannot write the profile (Is a directory)")
    try:
        with written_whole(path) as tmp:
            tmp.write_text(text)
    except OSError as exc:
        if exc.errno in FULL_DISK_ERRNOS:
            raise
        raise BadInputError(f"{path}: cannot write the profile ({exc.strerror or exc})") from None
