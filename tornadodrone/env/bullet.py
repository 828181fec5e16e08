"""The same World on PyBullet: reference physics and the ``--gui`` viewer.

:class:`BulletWorld` keeps the numpy World's arrays, episode draws (pads, wind, seeds) and
interface, but integrates the drones with PyBullet and detects contact with PyBullet's
collision engine. The onboard controllers (:mod:`tornadodrone.env.controllers`) and the
landing events (:func:`tornadodrone.env.contact.update_events`) are the numba World's own
compiled functions, so both backends judge landings by one implementation. Forces are applied
as gym-pybullet-drones does for the cf2x: one thrust per rotor at its arm position, the yaw
torque, drag and ground effect computed from the same formulas, and wind as a world-frame
force. It is slow (one Python loop per drone and step) and meant for N of a few.
"""

from __future__ import annotations

import os
from importlib.resources import files

import numpy as np

from tornadodrone.env import controllers, dynamics, physics
from tornadodrone.env import crazyflie as cf
from tornadodrone.env.world import World, rot_to_quat
from tornadodrone.profiles import EnvConfig


def _import_quietly():  # noqa: ANN202 - the pybullet module
    """pybullet, imported with file descriptor 2 on /dev/null: its C code prints its build time on stderr at import,
    which would be a second line beside a command's one-line error."""
    try:
        saved = os.dup(2)
    except OSError:  # no stderr at all: nothing to keep clean
        import pybullet

        return pybullet
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        import pybullet

        return pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


pb = _import_quietly()

_URDF = str(files("tornadodrone.env") / "assets" / "cf2x.urdf")


class BulletWorld(World):
    """A :class:`World` whose physics runs in PyBullet (``gui=True`` opens a viewer)."""

    def __init__(self, cfg: EnvConfig, n: int = 1, seed: int = 0, gui: bool = False) -> None:
        if cfg.physics_hz % cfg.policy_hz:  # all drones step together here: one tick count per policy step
            raise ValueError(f"BulletWorld needs policy_hz ({cfg.policy_hz}) to divide physics_hz ({cfg.physics_hz})")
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
            self._physics_step(self.controller_id)
        self.step_k += 1

    def step_rpm(self, rpm: np.ndarray, n_substeps: int = 1) -> None:
        self.rpm_cmd[:] = rpm
        for _ in range(n_substeps):
            self._physics_step(controllers.DIRECT_RPM)

    def _physics_step(self, controller_id: int) -> None:
        arrays = self.arrays()
        physics.command_rotors(controller_id, arrays, self.params)
        for i in range(self.n):
            self._apply_forces(i)
        pb.stepSimulation(physicsClientId=self.client)
        on_top, pad_side, floor = self._read_back()
        physics.landing_events(on_top, pad_side, floor, arrays, self.params)
        self.t_s += self.dt_s
        self.tick += 1
        physics.record_delays(arrays)

    def _apply_forces(self, i: int) -> None:
        """Rotor thrusts with ground effect, yaw torque, drag and wind on drone ``i``; the pad moves."""
        c, body, rpm = self.client, self.drones[i], self.rpm[i]
        R = np.array(pb.getMatrixFromQuaternion(self.quat[i])).reshape(3, 3)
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

    def _read_back(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Copy PyBullet's drone state into the arrays; return what each drone touched, (n,) bool each.

        Returns ``(on_top, pad_side, floor)``: contact with its pad's top face (centre over the
        square), with the pad anywhere else, with the floor.
        """
        c, half = self.client, self.cfg.pad.size_m / 2
        on_top, pad_side, floor = (np.zeros(self.n, dtype=np.bool_) for _ in range(3))
        for i in range(self.n):
            pos, quat = pb.getBasePositionAndOrientation(self.drones[i], physicsClientId=c)
            vel, omega_w = pb.getBaseVelocity(self.drones[i], physicsClientId=c)
            self.pos[i], self.quat[i], self.vel[i] = pos, quat, vel
            R = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)
            self.omega[i] = R.T @ np.array(omega_w)
            u, v, _ = self.pad.rot[i].T @ (self.pos[i] - self.pad.pos[i])
            for pt in pb.getContactPoints(self.drones[i], physicsClientId=c):
                other, contact_b = pt[2], np.array(pt[6])
                if other == self.plane:
                    floor[i] = True
                elif other == self.pads[i]:
                    top = (self.pad.rot[i].T @ (contact_b - self.pad.pos[i]))[2] > -1e-3
                    if top and abs(u) <= half and abs(v) <= half:
                        on_top[i] = True
                    else:
                        pad_side[i] = True
        return on_top, pad_side, floor

    def _surface_height(self, i: int, point: np.ndarray) -> float:
        u, v, w = self.pad.rot[i].T @ (point - self.pad.pos[i])
        half = self.cfg.pad.size_m / 2
        return float(w) if abs(u) <= half and abs(v) <= half and w >= 0 else float(point[2])

    def _jet(self, i: int) -> tuple[float, float, float]:
        P = self.params.phys
        origin = self.pad.pos[i] + self.pad.rot[i] @ self.jet_origin[i]
        direction = self.pad.rot[i] @ self.jet_dir[i]
        return dynamics.jet_force(*self.pos[i], *origin, *direction, self.jet_rpm[i], P.jet_force_ref_n,
                                 P.jet_rpm_ref, P.jet_nozzle_radius_m, P.jet_spread)  # fmt: skip
