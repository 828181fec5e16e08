"""Typed records of the batched world: what the compiled kernel reads and writes.

Every array record is a NamedTuple of numpy arrays with a leading drone axis ``n``; numba
passes NamedTuples of arrays to compiled code as they are, so the kernel takes a few records
instead of thirty positional arrays. The parameter records hold floats (and ints) only, so
numba passes them by value. Shapes, units and frames are written beside each field; float64
unless noted. Quaternions are scalar-last ``[qx, qy, qz, qw]`` rotating body -> world.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from tornadodrone.env import controllers
from tornadodrone.env import crazyflie as cf
from tornadodrone.env.controllers import ControllerParams, ControllerState
from tornadodrone.env.onboard import OnboardParams


class DroneState(NamedTuple):
    """Rigid-body state of every drone."""

    pos: np.ndarray  # (n, 3) [m, world] centre of mass
    quat: np.ndarray  # (n, 4) [qx, qy, qz, qw; body -> world]
    vel: np.ndarray  # (n, 3) [m/s, world]
    omega: np.ndarray  # (n, 3) [rad/s, body]
    rpm: np.ndarray  # (n, 4) [rpm] actual rotor speeds during the last physics step
    t_s: np.ndarray  # (n,) [s] episode time
    tick: np.ndarray  # (n,) int64 physics steps since the episode began (controller loop clock)


class Airframe(NamedTuple):
    """Per-episode body constants (domain randomisation)."""

    mass_kg: np.ndarray  # (n,) [kg]
    kf: np.ndarray  # (n,) [N/rpm^2] thrust per rotor per rpm^2
    km: np.ndarray  # (n,) [N m/rpm^2] yaw torque per rotor per rpm^2


class Setpoint(NamedTuple):
    """What the onboard controller is asked to fly (position mode; room for more modes later)."""

    pos: np.ndarray  # (n, 3) [m, world] target position
    yaw: np.ndarray  # (n,) [rad] target yaw


class Motors(NamedTuple):
    """Rotor commands; the actual speeds are :attr:`DroneState.rpm` (a motor lag may sit between)."""

    cmd_rpm: np.ndarray  # (n, 4) [rpm] commanded rotor speeds (controller output, or open loop)
    on: np.ndarray  # (n,) bool; False: rotors stopped (touchdown or crash cut them)


class PadArrays(NamedTuple):
    """The landing pads and the impeller jet that rides on each."""

    pos: np.ndarray  # (n, 3) [m, world] centre of the top face
    vel: np.ndarray  # (n, 3) [m/s, world] held over a policy step
    rot: np.ndarray  # (n, 3, 3) pad -> world; column 2 is the top normal
    jet_origin: np.ndarray  # (n, 3) [m, pad frame] nozzle centre
    jet_dir: np.ndarray  # (n, 3) [unit, pad frame] jet axis
    jet_rpm: np.ndarray  # (n,) [rpm] impeller speed; 0: off


class WindArrays(NamedTuple):
    """External forces."""

    ext_force: np.ndarray  # (n, 3) [N, world] training wind, held over a policy step (input)
    force: np.ndarray  # (n, 3) [N, world] total wind (ext + jet) of the last physics step (output)


class Events(NamedTuple):
    """Landing outcome and the touchdown record (see :mod:`tornadodrone.env.contact`)."""

    status: np.ndarray  # (n,) int8 Status
    crash_code: np.ndarray  # (n,) int8 Crash
    dwell_s: np.ndarray  # (n,) [s] time on the pad since touchdown
    td_pos: np.ndarray  # (n, 3) [m, pad frame] centre at touchdown
    td_rel_vel: np.ndarray  # (n, 3) [m/s, world] drone-vs-pad velocity at touchdown
    td_tilt: np.ndarray  # (n,) [rad] drone-vs-pad tilt at touchdown
    td_offset: np.ndarray  # (n,) [m] distance from the pad centre at touchdown, in the pad plane
    td_time: np.ndarray  # (n,) [s] episode time of touchdown
    rest_offset: np.ndarray  # (n,) [m] distance from the pad centre once at rest (end of the dwell)


class DelayLines(NamedTuple):
    """Rings at the physics rate: what mocap and the onboard estimator saw, what the radio carries.

    Slot ``tick % K`` holds the value of physics tick ``tick``; a ring of ``K = d + 1`` slots
    delays by ``d`` ticks (slot ``(tick + 1) % K`` is the oldest). See :mod:`tornadodrone.env.delay`.
    """

    meas: np.ndarray  # (n, Km, 16) [pos m, vel_est m/s, quat xyzw, omega rad/s, pad pos m] per tick
    setpoint: np.ndarray  # (n, Kc, 4) [m, m, m, rad] setpoints sent, one per tick
    vel_alpha: np.ndarray  # (n,) per-tick gain of the onboard velocity estimate's first-order lag


class Onboard(NamedTuple):
    """The drone's own state and errors (:mod:`tornadodrone.env.onboard`); unused while its stages are off."""

    est: np.ndarray  # (n, 6) [m, m/s, world] onboard position and velocity estimate
    frames: np.ndarray  # (n, K, 3) [m, world] the mocap frames in flight, one per estimator period
    vel_prev: np.ndarray  # (n, 3) [m/s, world] true velocity at the last estimator period (IMU synthesis)
    acc_bias: np.ndarray  # (n, 3) [m/s^2] accelerometer bias
    mocap_bias: np.ndarray  # (n, 3) [m] mocap origin bias
    thrust_tilt: np.ndarray  # (n, 2) sine of the thrust axis' tilt about body x and y
    rotor_gain: np.ndarray  # (n, 4) rotor-speed factor of each rotor's thrust spread
    disturbance: np.ndarray  # (n, 6) [N world, N m body] coloured force and torque, held over a policy step
    seed: np.ndarray  # (n,) uint64 episode seed: the kernel's noise streams


class WorldArrays(NamedTuple):
    """Every array record the kernel touches."""

    state: DroneState
    airframe: Airframe
    setpoint: Setpoint
    motors: Motors
    ctrl: ControllerState
    pad: PadArrays
    wind: WindArrays
    events: Events
    delay: DelayLines
    onboard: Onboard


class PhysicsParams(NamedTuple):
    """Rigid body and aerodynamics constants (cf2x)."""

    dt_s: float  # [s] physics step
    g: float  # [m/s^2]
    jxx: float  # [kg m^2]
    jyy: float
    jzz: float
    rotor_xy_m: float  # [m] |x| = |y| of every rotor in the body frame
    ge_coeff: float  # ground-effect coefficient
    prop_radius_m: float
    ge_h_clip_m: float  # [m] rotor heights below this are clipped in the ground effect
    drag_xy: float  # [N s/m per rad/s of rotor speed]
    drag_z: float
    jet_force_ref_n: float  # [N] jet force at the nozzle at jet_rpm_ref
    jet_rpm_ref: float  # [rpm]
    jet_nozzle_radius_m: float
    jet_spread: float  # growth of the jet half-width per metre along its axis


class ContactParams(NamedTuple):
    """Geometry of pad, body and arena, and the landing rules."""

    pad_half_m: float  # half side of the pad's square top
    pad_height_m: float  # height of the pad block under its top
    drone_radius_m: float  # collision cylinder
    drone_height_m: float
    friction_mu: float  # Coulomb friction with pad and floor
    arena_x: float  # arena is |x| <= arena_x, |y| <= arena_y, z <= arena_z [m]
    arena_y: float
    arena_z: float
    crash_tilt_cos: float  # cos of the tilt beyond which a flying drone has crashed
    land_max_speed_mps: float  # largest drone-vs-pad speed a touchdown may have
    land_max_tilt_rad: float  # largest drone-vs-pad tilt a touchdown may have
    land_dwell_s: float  # time on the pad after touchdown that makes a success
    lift_off_m: float  # a landed drone this far above the pad top has left it (a crash)
    cut_motors: float  # 1: touchdown and crashes cut the motors (the task); 0: they don't
    cut_delay_s: float  # [s] touchdown cuts the motors this long after first contact (mocap detection)
    restitution: float  # share of the normal speed a touchdown on the pad top bounces back with


class WorldParams(NamedTuple):
    """Every constant the kernel reads."""

    phys: PhysicsParams
    contact: ContactParams
    onboard: OnboardParams
    ctrl: ControllerParams


def physics_params(
    dt_s: float, *, jet_force_ref_n: float, jet_rpm_ref: float, jet_nozzle_radius_m: float, jet_spread: float
) -> PhysicsParams:
    """Rigid-body and aerodynamic constants of the cf2x at physics step ``dt_s`` [s]."""
    return PhysicsParams(
        dt_s, cf.GRAVITY_MPS2, *cf.INERTIA_KGM2, float(cf.ROTOR_XY_M[0, 0]), cf.GROUND_EFFECT_COEFF,
        cf.PROP_RADIUS_M, cf.GROUND_EFFECT_H_CLIP_M, cf.DRAG_COEFF_XY, cf.DRAG_COEFF_Z,
        jet_force_ref_n, jet_rpm_ref, jet_nozzle_radius_m, jet_spread,
    )  # fmt: skip


def contact_params(
    *,
    pad_half_m: float,
    pad_height_m: float,
    friction_mu: float,
    arena_m: tuple[float, float, float],
    crash_tilt_rad: float,
    land_max_speed_mps: float,
    land_max_tilt_rad: float,
    land_dwell_s: float,
    cut_motors: bool = True,
    lift_off_m: float = 0.03,  # a bounce back up (restitution < 0.7 at the 1 m/s touchdown limit) stays landed
    cut_delay_s: float = 0.0,
    restitution: float = 0.0,
) -> ContactParams:
    """Contact geometry and landing rules from the task (angles in rad)."""
    return ContactParams(
        pad_half_m, pad_height_m, cf.COLLISION_RADIUS_M, cf.COLLISION_HEIGHT_M, friction_mu, *arena_m,
        math.cos(crash_tilt_rad), land_max_speed_mps, land_max_tilt_rad, land_dwell_s, lift_off_m,
        float(cut_motors), cut_delay_s, restitution,
    )  # fmt: skip


# The compiled kernel is called with the records flattened into plain tuples of their leaves
# (numba types a nested NamedTuple argument in ~20 us, a plain tuple in ~1 us) and rebuilds them.
def leaves(rec: tuple) -> tuple:
    """The arrays / scalars of a (nested) record, depth first, in field order."""
    out: list = []
    for field in rec:
        out.extend(leaves(field) if isinstance(field, tuple) else (field,))
    return tuple(out)


@njit(cache=True, error_model="numpy")
def arrays_from_leaves(L):
    """:class:`WorldArrays` from the :func:`leaves` of one (controller state between fixed parts)."""
    return WorldArrays(
        DroneState(*L[0:7]), Airframe(*L[7:10]), Setpoint(*L[10:12]), Motors(*L[12:14]),
        controllers.state_from_leaves(L[14:-29]), PadArrays(*L[-29:-23]), WindArrays(*L[-23:-21]),
        Events(*L[-21:-12]), DelayLines(*L[-12:-9]), Onboard(*L[-9:]),
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def params_from_leaves(L):
    """:class:`WorldParams` from the :func:`leaves` of one."""
    return WorldParams(
        PhysicsParams(*L[0:15]), ContactParams(*L[15:31]), OnboardParams(*L[31:47]),
        controllers.params_from_leaves(L[47:]),
    )
