"""still_radius.py EPS SEED ACTOR SCENS R_STILL[:ZGAIN]...: the agent with its descend radius R_STILL m over a still
pad, rising to the file's radius at the still gate's full speed (0: the file's law), and its residual_z_still_gain
ZGAIN if given. Scenario names as common.py."""
import sys
from pathlib import Path
import numpy as np
import tornadodrone.env.action as action
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "round12" / "exp"))  # common.py
from common import like, table
from tornadodrone.policy import Agent

_plain = action.guidance_target
still_radius_m = [0.0]


def guidance_target(drone_pos_m, pad_pos_m, pad_vel_mps, g):
    r = still_radius_m[0]
    if r <= 0 or not hasattr(g, "residual_xy_full_mps"):
        return _plain(drone_pos_m, pad_pos_m, pad_vel_mps, g)
    moving = action._moving(np.linalg.norm(pad_vel_mps[:, :2], axis=1), g)
    out = _plain(drone_pos_m, pad_pos_m, pad_vel_mps, g)
    small = _plain(drone_pos_m, pad_pos_m, pad_vel_mps, g.model_copy(update={"descend_radius_m": r}))
    # descend only within r + (the file's grown radius - r) * the gate's moving fraction
    check_s = g.lookahead_s if g.descend_lookahead_s is None else g.descend_lookahead_s
    dist = np.linalg.norm(pad_pos_m[:, :2] + check_s * pad_vel_mps[:, :2] - drone_pos_m[:, :2], axis=1)
    speed = np.linalg.norm(pad_vel_mps[:, :2], axis=1)
    grown = action._grown(g.descend_radius_m, g.descend_radius_speed_s, speed, g.descend_radius_speed_above_mps)
    radius = r + (grown - r) * moving
    return np.where((dist >= radius)[:, None], small, out)

action.guidance_target = guidance_target
b = Agent.load(sys.argv[3])


def make(v):
    r, _, z = v.partition(":")
    still_radius_m[0] = float(r)
    return like(Agent, b, b.guidance.model_copy(update={"residual_z_still_gain": float(z)})) if z else b


table("still radius", 12, sys.argv[4].split(","), sys.argv[5:], make, int(sys.argv[1]), int(sys.argv[2]))
