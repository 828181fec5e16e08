"""vgate.py EPS SEED ACTOR SCENS VMAX...: hold the height (no descent) while the horizontal speed relative to the pad
exceeds VMAX m/s (0: off). Scenario names: the table's, fast6, fast8."""
import sys
import numpy as np
from common import like, table
from tornadodrone.policy import Agent
class V(Agent):
    vmax = 0.0
    def target(self, pos_m, raw_obs):
        t = super().target(pos_m, raw_obs)
        if self.vmax > 0:
            vrel = np.linalg.norm(raw_obs[:, 12:14], axis=1)
            hold = vrel > self.vmax
            t[hold, 2] = np.maximum(t[hold, 2], pos_m[hold, 2])
        return t
b = Agent.load(sys.argv[3])
def make(v):
    ag = like(V, b)
    ag.vmax = float(v)
    return ag
table("vmax", 8, sys.argv[4].split(","), sys.argv[5:], make, int(sys.argv[1]), int(sys.argv[2]), mean=False)
