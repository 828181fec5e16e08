"""deadband.py EPS SEED ACTOR SCENS D...: the agent with its horizontal action soft-thresholded by D
(sign(a) * max(0, |a| - D) / (1 - D): small corrections dropped, a full one kept; 0: as the file flies)."""
import sys
from pathlib import Path
import numpy as np
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "round12" / "exp"))  # common.py
from common import like, table
from tornadodrone.policy import Agent


class Deadband(Agent):
    d = 0.0

    def target(self, pos_m, raw_obs):
        a = np.array(self.act(self.observe(raw_obs)), dtype=float)
        if self.d > 0:
            xy = a[:, :2]
            a[:, :2] = np.sign(xy) * np.maximum(0.0, np.abs(xy) - self.d) / (1.0 - self.d)
        return self.action_target(pos_m, a, raw_obs)


b = Agent.load(sys.argv[3])


def make(v):
    ag = like(Deadband, b)
    ag.d = float(v)
    return ag


table("deadband", 9, sys.argv[4].split(","), sys.argv[5:], make, int(sys.argv[1]), int(sys.argv[2]))
