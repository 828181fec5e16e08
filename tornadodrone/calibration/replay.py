"""A logged flight flown again in the world: the same setpoints from the same start.

:func:`replay` puts one simulated drone per flight (times ``repeats``, each with its own
episode seed) where the real drone was just after take-off, sends it the logged setpoints at the
log's rate and writes what it did in the log's own column layout, so that
:func:`tornadodrone.calibration.flightlog.flight_metrics` measures real and simulated flights
the same way.

The real flights land on the floor. The world's floor ends an episode (a crash), so the replay
makes the floor a pad: a static pad top ``FLOOR_PAD_M`` wide at ``FLOOR_TOP_M``, with every
height shifted so that the drone rests on it as the real one rested on the floor. The motors stop
when the logged ones stopped (a real flight's own landing rule), not at the world's touchdown;
ground effect, the drop, bounce and friction are then the world's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from tornadodrone.calibration import flightlog as fl
from tornadodrone.env import crazyflie as cf
from tornadodrone.env import onboard
from tornadodrone.env.world import World
from tornadodrone.profiles import EnvConfig, LandingConfig, PadConfig, RealismConfig, StartConfig

LOG_HZ = 100  # NanoBench and `tornado fly` log at 100 Hz
FLOOR_PAD_M = 4.0  # [m] side of the pad that stands in for the floor
FLOOR_TOP_M = 0.5  # [m] its top's height in the world
TAKEOFF_CLEARANCE_M = 0.05  # the replay starts once the real drone is this far above its resting height
FLOOR_MU = 0.5


@dataclass(frozen=True)
class Start:
    """Where a replay starts: row ``k0`` of the log, and the log's resting height [m]."""

    k0: int
    rest_z_m: float


def find_start(log: pd.DataFrame) -> Start:
    """The first row after take-off: motors on and the drone ``TAKEOFF_CLEARANCE_M`` above its rest.

    A log that starts on the floor (NanoBench) rests first; one that starts in the air (``tornado
    fly`` logs from when the agent takes over) starts at its first row and rests where it landed,
    its last rows. Raises ``ValueError`` when neither gives a take-off.
    """
    z = log["pz"].to_numpy()
    motors = log[[f"motor_motor_m{j}" for j in range(1, 5)]].to_numpy().max(axis=1)
    head = max(5, min(50, len(z) // 10))
    in_air = motors[0] > 0 and z[0] > float(np.median(z[-head:])) + TAKEOFF_CLEARANCE_M
    rest_z = float(np.median(z[-head:] if in_air else z[:head]))
    airborne = np.flatnonzero((motors > 0) & (z > rest_z + TAKEOFF_CLEARANCE_M))
    if len(airborne) == 0:
        raise ValueError("the drone never took off: no row with the motors on above its resting height")
    return Start(int(airborne[0]), rest_z)


def replay_env(
    realism: RealismConfig, controller: str = "crazyflie-pid", duration_s: float = 60.0,
    motor_tau_s: float | None = None,
) -> EnvConfig:
    """The world a replay flies in: the floor as a still pad, the log's rate, the realism to compare."""
    return EnvConfig(
        controller=controller,
        motor_tau_s=motor_tau_s,
        policy_hz=LOG_HZ,
        episode_s=duration_s,
        arena_m=(3.0, 3.0, FLOOR_TOP_M + 3.0),
        pad=PadConfig(size_m=FLOOR_PAD_M, top_height_m=FLOOR_TOP_M, motions=["static"], friction_mu=FLOOR_MU),
        start=StartConfig(height_above_pad_m=(1.0, 1.0), radius_m=(0.0, 0.0)),
        landing=LandingConfig(max_speed_mps=3.0, max_tilt_deg=60.0, dwell_s=1.0),
        realism=realism,
    )


def replay(
    logs: list[pd.DataFrame], realism: RealismConfig, *, repeats: int = 1, seed: int = 0,
    controller: str = "crazyflie-pid", motor_tau_s: float | None = None,
) -> list[pd.DataFrame]:  # fmt: skip
    """Fly every log's setpoints ``repeats`` times; returns the simulated logs, flight-major.

    Args:
        logs: real flights in the NanoBench layout at :data:`LOG_HZ` (``fit.load_flights`` reads and
            resamples them; one row flies per world step).
        realism: the drone to fly them with.
        repeats: simulated drones per flight, each with its own episode seed.
        seed: seeds the episode seeds.
        controller: the onboard controller.
        motor_tau_s: the rotor lag (unset: the controller's).

    Returns:
        ``len(logs) * repeats`` logs in the same columns, from each flight's start row to its end
        (``t`` the log's own times).
    """
    starts = [find_start(log) for log in logs]
    steps = max(len(log) - s.k0 for log, s in zip(logs, starts, strict=True))
    env = replay_env(realism, controller, duration_s=steps / LOG_HZ + 5.0, motor_tau_s=motor_tau_s)
    n = len(logs) * repeats
    world = World(env, n=n, seed=seed, cut_motors=False)
    seeds = np.random.default_rng(seed).integers(0, 2**63, size=n, dtype=np.uint64)
    world.reset(seeds=seeds)
    world.pad.pos[:] = (0.0, 0.0, FLOOR_TOP_M)
    world.pad.vel[:] = 0.0
    resting = FLOOR_TOP_M + 0.5 * cf.COLLISION_HEIGHT_M  # the drone's centre resting on the pad
    shift = np.array([resting - s.rest_z_m for s in starts for _ in range(repeats)])  # log z -> world z

    def rows(name: str) -> np.ndarray:  # (n, steps) of a column from each start, held at the log's end
        out = np.empty((n, steps))
        for f, (log, s) in enumerate(zip(logs, starts, strict=True)):
            col = log[name].to_numpy()[s.k0 :]
            out[f * repeats : (f + 1) * repeats, : len(col)] = col
            out[f * repeats : (f + 1) * repeats, len(col) :] = col[-1]
        return out

    sp = np.stack([rows("sp_ctrltarget_x"), rows("sp_ctrltarget_y"), rows("sp_ctrltarget_z")], axis=2)
    stopped = np.maximum.reduce([rows(f"motor_motor_m{j}") for j in range(1, 5)]) <= 0.0  # (n, steps)
    sp[:, :, 2] += shift[:, None]
    first = lambda c: rows(c)[:, 0]  # noqa: E731
    pos = np.stack([first("px"), first("py"), first("pz") + shift], axis=1)
    vel = np.stack([first("vx"), first("vy"), first("vz")], axis=1)
    quat = np.stack([first("qx"), first("qy"), first("qz"), first("qw")], axis=1)
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    omega = np.stack([first("imu_gyro_x"), first("imu_gyro_y"), first("imu_gyro_z")], axis=1)
    world.place(np.arange(n), pos, vel, quat, omega, target=sp[:, 0])

    rec = {k: np.empty((n, steps, d)) for k, d in (("pos", 3), ("vel", 3), ("quat", 4), ("omega", 3), ("est", 6),
                                                   ("rpm", 4))}  # fmt: skip
    for k in range(steps):
        world.motors_on[stopped[:, k]] = False
        world.step(sp[:, k])
        rec["pos"][:, k], rec["vel"][:, k], rec["quat"][:, k] = world.pos, world.vel, world.quat
        rec["omega"][:, k], rec["rpm"][:, k] = world.omega, world.rpm
        rec["est"][:, k] = world.onboard.est if env.realism.onboard_estimator else np.hstack([world.pos, world.vel])

    out = []
    for f, (log, s) in enumerate(zip(logs, starts, strict=True)):
        m = len(log) - s.k0
        start_v = float(log["pwr_pm_vbat"].iloc[: max(1, s.k0)].median())
        for r in range(repeats):
            i = f * repeats + r
            out.append(_as_log(log.iloc[s.k0 :].reset_index(drop=True), {k: v[i, :m] for k, v in rec.items()},
                               shift[i], start_v, float(world.mass[i]), realism))  # fmt: skip
    return out


def _as_log(
    real: pd.DataFrame, sim: dict[str, np.ndarray], shift_m: float, start_v: float, mass_kg: float,
    realism: RealismConfig,
) -> pd.DataFrame:
    """A simulated flight in the log's columns (heights back in the log's frame)."""
    pos = sim["pos"].copy()
    pos[:, 2] -= shift_m
    est = sim["est"].copy()
    est[:, 2] -= shift_m
    thrust = cf.KF_N_PER_RPM2 * sim["rpm"] ** 2
    # The accelerometer as the log has it: specific force in g, body frame.
    acc = np.gradient(sim["vel"], 1.0 / LOG_HZ, axis=0) + np.array([0.0, 0.0, cf.GRAVITY_MPS2])
    acc_g = np.einsum("kji,kj->ki", _rotations(sim["quat"]), acc) / cf.GRAVITY_MPS2
    load = thrust.sum(axis=1) / (mass_kg * cf.GRAVITY_MPS2)  # the hover load is 1
    return fl.log_frame(
        real["t"].to_numpy(), pos=pos, quat=sim["quat"], vel=sim["vel"], acc_g=acc_g, gyro=sim["omega"],
        motors=np.clip(thrust / 0.12 * 65535.0, 0.0, 65535.0),  # a motor's share of full thrust, in counts
        est=est, setpoint=real[["sp_ctrltarget_x", "sp_ctrltarget_y", "sp_ctrltarget_z"]].to_numpy(),
        setpoint_yaw_deg=real["sp_ctrltarget_yaw"].to_numpy(),
        vbat_v=onboard.battery_voltage(load, 1.0 / LOG_HZ, start_v, realism),
    )  # fmt: skip


def _rotations(quat: np.ndarray) -> np.ndarray:
    """Body -> world rotation matrices (k, 3, 3) of scalar-last quaternions (k, 4)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(quat).as_matrix()
