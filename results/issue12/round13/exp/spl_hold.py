"""spl_hold.py EPS SEED ACTOR SCENS VMAX...: on still-pad scenarios, the agent with descend radius 0.04 m and its
height held while its horizontal speed relative to the pad exceeds VMAX m/s (0: no hold)."""
import sys
from pathlib import Path
import numpy as np
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "round12" / "exp"))  # common.py
from common import like, table
from tornadodrone.policy import Agent


class V(Agent):
    vmax = 0.0

    def target(self, pos_m, raw_obs):
        t = super().target(pos_m, raw_obs)
        if self.vmax > 0:
            hold = np.linalg.norm(raw_obs[:, 12:14], axis=1) > self.vmax
            t[hold, 2] = np.maximum(t[hold, 2], pos_m[hold, 2])
        return t


b = Agent.load(sys.argv[3])


def make(v):
    ag = like(V, b, b.guidance.model_copy(update={"descend_radius_m": 0.04}))
    ag.vmax = float(v)
    return ag


table("vmax", 8, sys.argv[4].split(","), sys.argv[5:], make, int(sys.argv[1]), int(sys.argv[2]))
