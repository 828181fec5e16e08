"""Crazyflie 2.x physical constants and the DSL cascaded PID gains (cf2x, SI units).

Values follow gym-pybullet-drones' ``cf2x.urdf`` and ``DSLPIDControl`` so that a policy
trained here meets the same plant the paper trained against.

Conventions used everywhere in the package:
    * world frame: z up, gravity along -z;
    * quaternions are scalar-last ``[qx, qy, qz, qw]`` (PyBullet's and cflib's order),
      rotating body -> world;
    * rotor ``i`` sits at ``ROTOR_XY_M[i]`` in the body frame (cf2x "X" layout).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

GRAVITY_MPS2 = 9.8

MASS_KG = 0.027
ARM_M = 0.0397
KF_N_PER_RPM2 = 3.16e-10
KM_NM_PER_RPM2 = 7.94e-12
INERTIA_KGM2 = (1.4e-5, 1.4e-5, 2.17e-5)
THRUST_TO_WEIGHT = 2.25
MAX_SPEED_MPS = 30.0 / 3.6
PROP_RADIUS_M = 0.0231348
GROUND_EFFECT_COEFF = 11.36859
DRAG_COEFF_XY = 9.1785e-7
DRAG_COEFF_Z = 10.311e-7
COLLISION_RADIUS_M = 0.06
COLLISION_HEIGHT_M = 0.025

PWM2RPM_SCALE = 0.2685
PWM2RPM_CONST = 4070.3
MIN_PWM = 20000.0
MAX_PWM = 65535.0

HOVER_RPM = math.sqrt(GRAVITY_MPS2 * MASS_KG / (4 * KF_N_PER_RPM2))
MAX_RPM = math.sqrt(THRUST_TO_WEIGHT * GRAVITY_MPS2 * MASS_KG / (4 * KF_N_PER_RPM2))
MAX_THRUST_N = 4 * KF_N_PER_RPM2 * MAX_RPM**2
# Below this rotor height the ground-effect formula is clipped (gym-pybullet-drones' GND_EFF_H_CLIP).
GROUND_EFFECT_H_CLIP_M = (
    0.25
    * PROP_RADIUS_M
    * math.sqrt(15 * MAX_RPM**2 * KF_N_PER_RPM2 * GROUND_EFFECT_COEFF / MAX_THRUST_N)
)

_ROTOR_OFFSET_M = ARM_M / math.sqrt(2.0)
# Rotor positions in the body frame, index order as the cf2x mixer: 0 (+x,-y), 1 (-x,-y), 2 (-x,+y), 3 (+x,+y).
ROTOR_XY_M = np.array(
    [
        [_ROTOR_OFFSET_M, -_ROTOR_OFFSET_M],
        [-_ROTOR_OFFSET_M, -_ROTOR_OFFSET_M],
        [-_ROTOR_OFFSET_M, _ROTOR_OFFSET_M],
        [_ROTOR_OFFSET_M, _ROTOR_OFFSET_M],
    ]
)
# Rows: rotor; columns: roll, pitch, yaw torque command (PWM units).
MIXER = np.array([[-0.5, -0.5, -1.0], [-0.5, 0.5, 1.0], [0.5, 0.5, -1.0], [0.5, -0.5, 1.0]])


class PidGains(NamedTuple):
    """DSL PID gains for the cf2x (position in N per m, attitude in PWM per rad)."""

    pos_p: tuple[float, float, float] = (0.4, 0.4, 1.25)
    pos_i: tuple[float, float, float] = (0.05, 0.05, 0.05)
    pos_d: tuple[float, float, float] = (0.2, 0.2, 0.5)
    pos_int_limit_xy: float = 2.0
    pos_int_limit_z: float = 0.15
    att_p: tuple[float, float, float] = (70000.0, 70000.0, 60000.0)
    att_i: tuple[float, float, float] = (0.0, 0.0, 500.0)
    att_d: tuple[float, float, float] = (20000.0, 20000.0, 12000.0)
    att_int_limit_rp: float = 1.0
    att_int_limit_yaw: float = 1500.0
    torque_limit: float = 3200.0
