"""The batched landing world: N Crazyflies, N pads, wind, contact and landing events.

A :class:`World` holds plain numpy arrays with a leading drone axis, grouped into the typed
records of :mod:`tornadodrone.env.records`, and advances them with the compiled kernel in
:mod:`tornadodrone.env.physics`. One drone is ``n = 1``. The gymnasium
env, the SB3 VecEnv, the evaluator and the flight emulator are all views over a World.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from scipy.spatial.transform import Rotation

from tornadodrone.env import contact, controllers, delay, estimation, onboard, physics, records, rng, wind
from tornadodrone.env import crazyflie as cf
from tornadodrone.env import pad as padlib
from tornadodrone.profiles import EnvConfig


class Status(IntEnum):
    """Landing status of a drone within its episode."""

    FLYING = contact.FLYING
    LANDED = contact.LANDED  # touched down, waiting out the dwell time
    SUCCESS = contact.SUCCESS
    CRASHED = contact.CRASHED


class Crash(IntEnum):
    """Why a drone crashed."""

    NONE = contact.CRASH_NONE
    TILT = contact.CRASH_TILT
    FLOOR = contact.CRASH_FLOOR
    PAD_SIDE = contact.CRASH_PAD_SIDE
    ARENA = contact.CRASH_ARENA
    HARD_LANDING = contact.CRASH_HARD_LANDING
    SLID_OFF = contact.CRASH_SLID_OFF


def quat_to_rpy(quat: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw [rad] (ZYX Euler) of scalar-last quaternions: (n, 4) -> (n, 3)."""
    x, y, z, w = quat.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=1)


def rot_to_quat(R: np.ndarray) -> np.ndarray:
    """Scalar-last unit quaternion [qx, qy, qz, qw], qw >= 0, of a rotation matrix (3, 3) (scipy's ``Rotation``).

    Every rotation, half turns included.
    """
    return Rotation.from_matrix(np.asarray(R, float)).as_quat(canonical=True)


# World attributes that :meth:`World.arrays` puts into the kernel's records.
_RECORD_ATTRS = frozenset(
    "pos quat vel omega rpm t_s tick mass kf km target target_yaw rpm_cmd motors_on ctrl_state pad jet_origin "
    "jet_dir jet_rpm ext_force wind_force status crash_code dwell_s td_pos td_rel_vel td_tilt td_offset "
    "td_time rest_offset delay_lines onboard".split()
)


class World:
    """N drones landing on N moving pads, stepped together.

    Args:
        cfg: the world and task (``profile.env``).
        n: number of drones (and pads).
        seed: seeds the draw of episode seeds when :meth:`reset` is not given them.
        cut_motors: touchdown and crashes cut the motors (the task's rule); the flight emulator
            turns this off, since there the flight code decides.

    State arrays (all float64 unless noted):
        pos (n, 3) [m, world]; quat (n, 4) [qx, qy, qz, qw; body -> world];
        vel (n, 3) [m/s, world]; omega (n, 3) [rad/s, body]; rpm (n, 4) last rotor speeds;
        t_s (n,) episode time; status (n,) int8 :class:`Status`; crash_code (n,) int8
        :class:`Crash`; touchdown records td_* (offset [m], relative velocity [m/s],
        tilt [rad], time [s], position in the pad frame [m]); wind_force (n, 3) [N, world]
        acting during the last physics step; pad: :class:`~tornadodrone.env.pad.PadState`;
        rpm_cmd (n, 4) commanded rotor speeds [rpm] (``rpm`` are the actual ones); tick (n,)
        int64 physics steps this episode; ctrl_state: every onboard controller's state
        (:mod:`tornadodrone.env.controllers`). :meth:`arrays` groups them into the kernel's
        records (:mod:`tornadodrone.env.records`); ``controller_id`` picks what :meth:`step` flies.
    """

    def __init__(self, cfg: EnvConfig, n: int = 1, seed: int = 0, cut_motors: bool = True) -> None:
        self.cfg = cfg
        self.n = n
        self.dt_s = 1.0 / cfg.physics_hz
        self.substeps = cfg.substeps
        self._seed_rng = np.random.default_rng(seed)
        # The onboard controller :meth:`step` flies with: the profile's (env.controller).
        self.controller_id = controllers.PROFILE_IDS[cfg.controller]
        self.params = self._make_params(cut_motors)
        z = lambda *shape: np.zeros(shape)  # noqa: E731
        self.pos, self.vel, self.omega = z(n, 3), z(n, 3), z(n, 3)
        self.quat = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
        self.rpm = z(n, 4)
        self.ctrl_state = controllers.make_state(n)
        # The DSL PID's integrals, as views (the World's attributes since before the seam).
        self.int_pos, self.int_rot = self.ctrl_state.dsl.int_pos, self.ctrl_state.dsl.int_rot
        self.tick = np.zeros(n, dtype=np.int64)  # physics steps this episode (controller loop clock)
        self.target = z(n, 3)
        self.target_yaw = z(n)
        self.mass = np.full(n, cf.MASS_KG)
        self.kf = np.full(n, cf.KF_N_PER_RPM2)
        self.km = np.full(n, cf.KM_NM_PER_RPM2)
        self.ext_force = z(n, 3)
        self.jet_origin, self.jet_dir = z(n, 3), z(n, 3)
        self.jet_rpm = z(n)
        self.status = np.zeros(n, dtype=np.int8)
        self.crash_code = np.zeros(n, dtype=np.int8)
        self.motors_on = np.ones(n, dtype=np.bool_)
        self.dwell_s, self.t_s = z(n), z(n)
        self.td_pos, self.td_rel_vel = z(n, 3), z(n, 3)
        self.td_tilt, self.td_offset, self.td_time = z(n), z(n), z(n)
        self.rest_offset = z(n)
        self.wind_force = z(n, 3)
        self.pad = padlib.PadState(n)
        self.episode_seed = np.zeros(n, dtype=np.uint64)
        self.step_k = np.zeros(n, dtype=np.int64)  # policy steps taken this episode
        self.windy = np.zeros(n, dtype=bool)
        self.rpm_cmd = z(n, 4)  # commanded rotor speeds [rpm]; self.rpm are the actual ones
        self._make_sensing(cfg)

    def _make_sensing(self, cfg: EnvConfig) -> None:
        """Delay rings and estimators of ``cfg.realism`` (see :mod:`tornadodrone.env.delay`)."""
        real = cfg.realism
        self.latency_ticks = delay.ticks(real.latency_s, cfg.physics_hz)
        self.command_latency_ticks = delay.ticks(real.command_latency_s, cfg.physics_hz)
        alpha = delay.vel_alpha(real.velocity_tau_s, self.dt_s)
        self.delay_lines = delay.make_lines(self.n, self.latency_ticks, self.command_latency_ticks, alpha)
        self.pad_vel_estimator = estimation.PadVelocityEstimator(self.n, real.pad_velocity_tau_s)
        n = self.n
        self.onboard = records.Onboard(
            est=np.zeros((n, 6)), frames=np.zeros((n, onboard.frame_slots(cfg.physics_hz, real), 3)),
            vel_prev=np.zeros((n, 3)), acc_bias=np.zeros((n, 3)), mocap_bias=np.zeros((n, 3)),
            thrust_tilt=np.zeros((n, 2)), rotor_gain=np.ones((n, 4)), disturbance=np.zeros((n, 6)),
            seed=self.episode_seed,
        )  # fmt: skip
    def _make_params(self, cut_motors: bool) -> records.WorldParams:
        cfg = self.cfg
        land, imp = cfg.landing, cfg.wind.impeller
        phys = records.physics_params(
            self.dt_s,
            jet_force_ref_n=imp.force_ref_n,
            jet_rpm_ref=imp.rpm_ref,
            jet_nozzle_radius_m=imp.nozzle_radius_m,
            jet_spread=imp.spread,
        )
        touch = records.contact_params(
            pad_half_m=cfg.pad.size_m / 2,
            pad_height_m=cfg.pad.size_m,
            friction_mu=cfg.pad.friction_mu,
            arena_m=cfg.arena_m,
            crash_tilt_rad=np.radians(land.crash_tilt_deg),
            land_max_speed_mps=land.max_speed_mps,
            land_max_tilt_rad=np.radians(land.max_tilt_deg),
            land_dwell_s=land.dwell_s,
            cut_motors=cut_motors,
            cut_delay_s=cfg.realism.motor_cut_delay_s,
            restitution=cfg.realism.restitution,
        )
        board = onboard.make_params(cfg.physics_hz, cfg.realism)
        return records.WorldParams(phys, touch, board, controllers.make_params(self.dt_s, cfg.motor_tau_s))

    # ------------------------------------------------------------------ episodes
    def reset(self, mask: np.ndarray | None = None, seeds: np.ndarray | None = None) -> None:
        """Start new episodes for the drones in ``mask`` (all if None).

        Args:
            mask: (n,) bool, drones to reset.
            seeds: (k,) episode seeds for the k masked drones; drawn from the world seed if None.
                An episode is a pure function of its seed.
        """
        idx = np.arange(self.n) if mask is None else np.flatnonzero(mask)
        if len(idx) == 0:
            return
        if seeds is None:
            seeds = self._seed_rng.integers(0, 2**63, size=len(idx), dtype=np.uint64)
        seeds = np.asarray(seeds, dtype=np.uint64)
        cfg = self.cfg
        self.episode_seed[idx] = seeds
        padlib.reset_pad(self.pad, idx, seeds, cfg.pad)
        u = lambda stream, lo=0.0, hi=1.0: rng.uniform(seeds, 0, stream, lo, hi)  # noqa: E731
        r = np.sqrt(u(100, cfg.start.radius_m[0] ** 2, cfg.start.radius_m[1] ** 2))
        phi = u(101, 0.0, 2 * np.pi)
        h = u(102, *cfg.start.height_above_pad_m)
        start = self.pad.pos[idx] + np.stack([r * np.cos(phi), r * np.sin(phi), h], axis=1)
        self.pos[idx] = start
        self.target[idx] = start
        self.vel[idx] = 0.0
        self.omega[idx] = 0.0
        self.quat[idx] = [0.0, 0.0, 0.0, 1.0]
        controllers.reset_state(self.ctrl_state, idx)
        self.tick[idx] = 0
        self.rpm[idx] = cf.HOVER_RPM
        real = cfg.realism
        self.mass[idx] = (cf.MASS_KG + real.payload_kg) * u(103, 1 - real.mass_rand, 1 + real.mass_rand)
        motor = u(104, 1 - real.motor_rand, 1 + real.motor_rand)
        self.kf[idx] = cf.KF_N_PER_RPM2 * motor
        self.km[idx] = cf.KM_NM_PER_RPM2 * motor
        self.status[idx] = Status.FLYING
        self.crash_code[idx] = Crash.NONE
        self.motors_on[idx] = True
        for arr in (self.dwell_s, self.t_s, self.td_tilt, self.td_offset, self.td_time, self.rest_offset):
            arr[idx] = 0.0
        self.td_pos[idx] = 0.0
        self.td_rel_vel[idx] = 0.0
        self.wind_force[idx] = 0.0
        self.ext_force[idx] = 0.0
        self.step_k[idx] = 0
        self.windy[idx] = wind.draw_windy(seeds, cfg.wind.training)
        origin, direction = wind.impeller_geometry(cfg.wind.impeller)
        self.jet_origin[idx] = origin
        self.jet_dir[idx] = direction
        imp = cfg.wind.impeller
        rpm = np.full(len(idx), imp.rpm) if imp.rpm_range is None else u(105, *imp.rpm_range)
        self.jet_rpm[idx] = np.where(u(106) < imp.episode_prob, rpm, 0.0)
        self._reset_sensing(idx)
        self._reset_onboard(idx, seeds)

    def place(
        self, idx: np.ndarray, pos: np.ndarray, vel: np.ndarray, quat: np.ndarray, omega: np.ndarray,
        target: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        """Put drones ``idx`` (k,) into a given state, just after :meth:`reset` (a replay's start).

        ``pos``, ``vel`` (k, 3) [m, m/s, world], ``quat`` (k, 4) scalar-last, ``omega`` (k, 3)
        [rad/s, body], ``target`` (k, 3) [m] the first setpoint (default: ``pos``). The target yaw is the
        heading the drone is placed with, which it holds. The controllers start afresh from this state,
        the delay rings and the onboard estimate hold it.
        """
        idx = np.asarray(idx)
        self.pos[idx], self.vel[idx], self.quat[idx], self.omega[idx] = pos, vel, quat, omega
        self.target[idx] = pos if target is None else target
        self.target_yaw[idx] = quat_to_rpy(np.asarray(quat, dtype=float).reshape(-1, 4))[:, 2]
        controllers.reset_state(self.ctrl_state, idx)
        self._reset_sensing(idx)
        self._reset_onboard(idx, self.episode_seed[idx])

    def _reset_onboard(self, idx: np.ndarray, seeds: np.ndarray) -> None:
        """Drones ``idx`` start with a fresh airframe, an estimate at the true start and a disturbance draw."""
        real, b = self.cfg.realism, self.onboard
        for name, value in onboard.draw_episode(seeds, real).items():
            getattr(b, name)[idx] = value
        b.est[idx, :3] = self.pos[idx]
        b.est[idx, 3:] = self.vel[idx]
        b.frames[idx] = self.pos[idx, None, :]
        b.vel_prev[idx] = self.vel[idx]
        b.disturbance[idx] = onboard.stationary_disturbance(seeds, real)

    def _reset_sensing(self, idx: np.ndarray) -> None:
        """Rings of drones ``idx`` hold the start state and setpoint; pad-velocity estimates start over."""
        state = np.concatenate([self.pos[idx], self.vel[idx], self.quat[idx], self.omega[idx], self.pad.pos[idx]], 1)
        setpoint = np.concatenate([self.target[idx], self.target_yaw[idx, None]], axis=1)
        delay.reset_lines(self.delay_lines, idx, state, setpoint)
        mask = np.zeros(self.n, dtype=bool)
        mask[idx] = True
        self.pad_vel_estimator.reset(mask)

    # ------------------------------------------------------------------ stepping
    def __setattr__(self, name: str, value) -> None:
        # Rebinding an array attribute (rather than writing into it) must reach the kernel too.
        if name in _RECORD_ATTRS:
            self.__dict__["_records"] = None
        object.__setattr__(self, name, value)

    def arrays(self) -> records.WorldArrays:
        """The World's arrays as the kernel's records (the same arrays: writing them writes the World).

        Built once and kept (building costs microseconds per policy step); rebinding an attribute
        of the World or one of the pad's arrays builds them afresh.
        """
        r = self.__dict__.get("_records")
        pad = self.pad
        if r is None or r.pad.pos is not pad.pos or r.pad.vel is not pad.vel or r.pad.rot is not pad.rot:
            r = self.__dict__["_records"] = self._build_arrays()
        return r

    def _build_arrays(self) -> records.WorldArrays:
        return records.WorldArrays(
            state=records.DroneState(self.pos, self.quat, self.vel, self.omega, self.rpm, self.t_s, self.tick),
            airframe=records.Airframe(self.mass, self.kf, self.km),
            setpoint=records.Setpoint(self.target, self.target_yaw),
            motors=records.Motors(self.rpm_cmd, self.motors_on),
            ctrl=self.ctrl_state,
            pad=records.PadArrays(self.pad.pos, self.pad.vel, self.pad.rot, self.jet_origin, self.jet_dir,
                                  self.jet_rpm),
            wind=records.WindArrays(self.ext_force, self.wind_force),
            events=records.Events(self.status, self.crash_code, self.dwell_s, self.td_pos, self.td_rel_vel,
                                  self.td_tilt, self.td_offset, self.td_time, self.rest_offset),
            delay=self.delay_lines,
            onboard=self.onboard,
        )  # fmt: skip

    def _begin_policy_step(self) -> None:
        padlib.update_pad(self.pad, self.t_s, 1.0 / self.cfg.policy_hz, self.episode_seed, self.cfg.pad)
        self.ext_force[:] = wind.training_force(self.episode_seed, self.step_k, self.windy, self.cfg.wind.training)

    def step(self, target_pos: np.ndarray) -> None:
        """One policy step: the onboard controller (``controller_id``) flies the drones to ``target_pos`` (n, 3) [m]."""
        self._begin_policy_step()
        self.target[:] = target_pos
        physics.step_drones(self._ticks(), self.controller_id, self.arrays(), self.params)
        self.step_k += 1

    def _ticks(self) -> int | np.ndarray:
        """Physics steps of each drone's policy step: ``substeps``, or (n,) where ``policy_hz`` does not divide it."""
        if self.cfg.physics_hz % self.cfg.policy_hz == 0:
            return self.substeps
        return self.cfg.ticks_per_step(self.step_k)

    def step_rpm(self, rpm: np.ndarray, n_substeps: int = 1) -> None:
        """Open loop: hold rotor speeds ``rpm`` (n, 4) for ``n_substeps`` physics steps (pads still)."""
        self.rpm_cmd[:] = rpm
        physics.step_drones(n_substeps, controllers.DIRECT_RPM, self.arrays(), self.params)

    # ------------------------------------------------------------------ views
    def sensed(self, delayed: bool) -> np.ndarray:
        """The measurement rows (n, 16) of :mod:`~tornadodrone.env.delay`: ``latency_ticks`` ago, or now."""
        if delay.live(self.delay_lines):
            return delay.read(self.delay_lines, self.tick, delayed)
        return np.concatenate([self.pos, self.vel, self.quat, self.omega, self.pad.pos], axis=1)

    @property
    def rpy(self) -> np.ndarray:
        """Roll, pitch, yaw [rad]: (n, 3)."""
        return quat_to_rpy(self.quat)

    @property
    def done(self) -> np.ndarray:
        """(n,) bool: the landing outcome is final (success or crash)."""
        return self.status >= Status.SUCCESS

    @property
    def tilt_rad(self) -> np.ndarray:
        """Angle between body z and world z [rad]: (n,)."""
        x, y = self.quat[:, 0], self.quat[:, 1]
        return np.arccos(np.clip(1 - 2 * (x * x + y * y), -1.0, 1.0))
