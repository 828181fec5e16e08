"""The same World on PyBullet: reference physics and the ``--gui`` viewer.

:class:`BulletWorld` keeps the numpy World's arrays, episode draws (pads, wind, seeds) and
interface, but integrates the drones with PyBullet and detects contact with PyBullet's
collision engine. Forces are applied as gym-pybullet-drones does for the cf2x: one thrust per
rotor at its arm position, the yaw torque, drag and ground effect computed from the same
formulas, and wind as a world-frame force. It is slow (one Python loop per drone and step) and
meant for N of a few.
"""

from __future__ import annotations

from importlib.resources import files

import numpy as np
import pybullet as pb

from tornadodrone.env import crazyflie as cf
from tornadodrone.env import physics
from tornadodrone.env.world import Crash, Status, World, rot_to_quat
from tornadodrone.profiles import EnvConfig

_URDF = str(files("tornadodrone.env") / "assets" / "cf2x.urdf")


class BulletWorld(World):
    """A :class:`World` whose physics runs in PyBullet (``gui=True`` opens a viewer)."""

    def __init__(self, cfg: EnvConfig, n: int = 1, seed: int = 0, gui: bool = False) -> None:
        super().__init__(cfg, n, seed)
        self.client = pb.connect(pb.GUI if gui else pb.DIRECT)
        c = self.client
        pb.setGravity(0, 0, -cf.GRAVITY_MPS2, physicsClientId=c)
        pb.setTimeStep(self.dt_s, physicsClientId=c)
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        self.plane = pb.createMultiBody(0, plane, physicsClientId=c)
        half = cfg.pad.size_m / 2
        box = pb.createCollisionShape(
            pb.GEOM_BOX, halfExtents=[half, half, half], collisionFramePosition=[0, 0, -half], physicsClientId=c
        )
        vis = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=[half, half, half], visualFramePosition=[0, 0, -half],
            rgbaColor=[0.8, 0.2, 0.2, 1], physicsClientId=c,
        )  # fmt: skip
        self.pads = [pb.createMultiBody(0, box, vis, physicsClientId=c) for _ in range(n)]
        # Inertia from the URDF, not from the collision cylinder (PyBullet's default).
        flags = pb.URDF_USE_INERTIA_FROM_FILE
        self.drones = [pb.loadURDF(_URDF, [0, 0, 1], flags=flags, physicsClientId=c) for _ in range(n)]
        for body in self.drones + self.pads:
            pb.changeDynamics(body, -1, linearDamping=0, angularDamping=0, lateralFriction=cfg.pad.friction_mu,
                              restitution=0.0, physicsClientId=c)  # fmt: skip
        # Episodes share the client but not the space: a drone touches only its own pad and the floor.
        for i, drone in enumerate(self.drones):
            for j in range(n):
                if j != i:
                    pb.setCollisionFilterPair(drone, self.pads[j], -1, -1, 0, physicsClientId=c)
                if j > i:
                    pb.setCollisionFilterPair(drone, self.drones[j], -1, -1, 0, physicsClientId=c)
        self._sync_bodies()

    def close(self) -> None:
        if pb.isConnected(self.client):
            pb.disconnect(self.client)

    # ---------------------------------------------------------------- state exchange
    def _sync_bodies(self, idx=None) -> None:
        """Push the arrays' drone and pad state into PyBullet."""
        c = self.client
        for i in range(self.n) if idx is None else idx:
            pb.resetBasePositionAndOrientation(self.drones[i], self.pos[i], self.quat[i], physicsClientId=c)
            R = np.array(pb.getMatrixFromQuaternion(self.quat[i])).reshape(3, 3)
            pb.resetBaseVelocity(self.drones[i], self.vel[i], R @ self.omega[i], physicsClientId=c)
            self._place_pad(i)

    def _place_pad(self, i: int) -> None:
        quat = rot_to_quat(self.pad.rot[i])
        pb.resetBasePositionAndOrientation(self.pads[i], self.pad.pos[i], quat, physicsClientId=self.client)

    def reset(self, mask: np.ndarray | None = None, seeds: np.ndarray | None = None) -> None:
        super().reset(mask, seeds)
        if hasattr(self, "drones"):
            self._sync_bodies(range(self.n) if mask is None else np.flatnonzero(mask))

    # ---------------------------------------------------------------- stepping
    def step(self, target_pos: np.ndarray) -> None:
        self._begin_policy_step()
        self.target[:] = target_pos
        for _ in range(self.substeps):
            self._physics_step(use_pid=True)
        self.step_k += 1

    def step_rpm(self, rpm: np.ndarray, n_substeps: int = 1) -> None:
        self._rpm_cmd[:] = rpm
        for _ in range(n_substeps):
            self._physics_step(use_pid=False)

    def _physics_step(self, use_pid: bool) -> None:
        c, P = self.client, self.params
        for i in range(self.n):
            body = self.drones[i]
            R = np.array(pb.getMatrixFromQuaternion(self.quat[i])).reshape(3, 3)
            if not self.motors_on[i]:
                self.rpm[i] = 0.0
            elif use_pid:
                out = physics.pid_rpm(
                    *self.target[i], self.target_yaw[i], *self.pos[i], *self.vel[i], tuple(R.ravel()),
                    *self.omega[i], *self.int_pos[i], *self.int_rot[i], P,
                )  # fmt: skip
                self.rpm[i], self.int_pos[i], self.int_rot[i] = out[0:4], out[4:7], out[7:10]
            else:
                self.rpm[i] = self._rpm_cmd[i]
            rpm = self.rpm[i]
            forces = self.kf[i] * rpm**2
            if R[2, 2] > 0:  # ground effect, from what is under each rotor
                rotors = self.pos[i] + np.column_stack([cf.ROTOR_XY_M, np.zeros(4)]) @ R.T
                heights = np.array([self._surface_height(i, r) for r in rotors])
                h = np.maximum(heights, cf.GROUND_EFFECT_H_CLIP_M)
                forces = forces * (1 + cf.GROUND_EFFECT_COEFF * (cf.PROP_RADIUS_M / (4 * h)) ** 2)
            for k in range(4):
                pb.applyExternalForce(body, -1, [0, 0, forces[k]], [*cf.ROTOR_XY_M[k], 0], pb.LINK_FRAME,
                                      physicsClientId=c)  # fmt: skip
            tau_z = self.km[i] * (-rpm[0] ** 2 + rpm[1] ** 2 - rpm[2] ** 2 + rpm[3] ** 2)
            pb.applyExternalTorque(body, -1, [0, 0, tau_z], pb.LINK_FRAME, physicsClientId=c)
            spin = rpm.sum() * 2 * np.pi / 60
            drag_body = -np.array([cf.DRAG_COEFF_XY, cf.DRAG_COEFF_XY, cf.DRAG_COEFF_Z]) * spin * (R.T @ self.vel[i])
            wind_f = self.ext_force[i] + np.array(self._jet(i))
            self.wind_force[i] = wind_f
            total = R @ drag_body + wind_f
            pb.applyExternalForce(body, -1, total.tolist(), self.pos[i].tolist(), pb.WORLD_FRAME, physicsClientId=c)
            # The pad is moved kinematically along its commanded velocity.
            self.pad.pos[i] += self.pad.vel[i] * self.dt_s
            self._place_pad(i)
            pb.resetBaseVelocity(self.pads[i], self.pad.vel[i], [0, 0, 0], physicsClientId=c)
        pb.stepSimulation(physicsClientId=c)
        for i in range(self.n):
            pos, quat = pb.getBasePositionAndOrientation(self.drones[i], physicsClientId=c)
            vel, omega_w = pb.getBaseVelocity(self.drones[i], physicsClientId=c)
            self.pos[i], self.quat[i], self.vel[i] = pos, quat, vel
            R = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)
            self.omega[i] = R.T @ np.array(omega_w)
            self.t_s[i] += self.dt_s
            self._contact_events(i, R)

    def _surface_height(self, i: int, point: np.ndarray) -> float:
        u, v, w = self.pad.rot[i].T @ (point - self.pad.pos[i])
        half = self.cfg.pad.size_m / 2
        return float(w) if abs(u) <= half and abs(v) <= half and w >= 0 else float(point[2])

    def _jet(self, i: int) -> tuple[float, float, float]:
        P = self.params
        origin = self.pad.pos[i] + self.pad.rot[i] @ self.jet_origin[i]
        direction = self.pad.rot[i] @ self.jet_dir[i]
        return physics.jet_force(*self.pos[i], *origin, *direction, self.jet_rpm[i], P.jet_force_ref_n,
                                 P.jet_rpm_ref, P.jet_nozzle_radius_m, P.jet_spread)  # fmt: skip

    def _contact_events(self, i: int, R: np.ndarray) -> None:
        """Touchdown and crash detection from PyBullet's contact points."""
        c, P, st = self.client, self.params, self.status[i]
        half = self.cfg.pad.size_m / 2
        u, v, w = self.pad.rot[i].T @ (self.pos[i] - self.pad.pos[i])
        on_top = False
        for pt in pb.getContactPoints(self.drones[i], physicsClientId=c):
            other, contact_b = pt[2], np.array(pt[6])
            if other == self.plane and st in (Status.FLYING, Status.LANDED):
                st, self.crash_code[i] = Status.CRASHED, Crash.FLOOR
            elif other == self.pads[i]:
                top = (self.pad.rot[i].T @ (contact_b - self.pad.pos[i]))[2] > -1e-3
                if top and abs(u) <= half and abs(v) <= half:
                    on_top = True
                elif st in (Status.FLYING, Status.LANDED):
                    st, self.crash_code[i] = Status.CRASHED, Crash.PAD_SIDE
        if on_top and st == Status.FLYING:
            rel = self.vel[i] - self.pad.vel[i]
            tilt = float(np.arccos(np.clip(abs(R[:, 2] @ self.pad.rot[i][:, 2]), -1, 1)))
            self.td_pos[i], self.td_rel_vel[i], self.td_tilt[i] = (u, v, w), rel, tilt
            self.td_offset[i], self.td_time[i] = np.hypot(u, v), self.t_s[i]
            self.motors_on[i] = False
            if np.linalg.norm(rel) > P.land_max_speed_mps or tilt > P.land_max_tilt_rad:
                st, self.crash_code[i] = Status.CRASHED, Crash.HARD_LANDING
            else:
                st, self.dwell_s[i] = Status.LANDED, 0.0
        elif st == Status.LANDED:
            if abs(u) > half or abs(v) > half:
                st, self.crash_code[i] = Status.CRASHED, Crash.SLID_OFF
            else:
                self.dwell_s[i] += self.dt_s
                if self.dwell_s[i] >= P.land_dwell_s:
                    st = Status.SUCCESS
        if st == Status.FLYING:
            if R[2, 2] < P.crash_tilt_cos:
                st, self.crash_code[i] = Status.CRASHED, Crash.TILT
            elif abs(self.pos[i, 0]) > P.arena_x or abs(self.pos[i, 1]) > P.arena_y or self.pos[i, 2] > P.arena_z:
                st, self.crash_code[i] = Status.CRASHED, Crash.ARENA
        if st == Status.CRASHED:
            self.motors_on[i] = False
        self.status[i] = st
