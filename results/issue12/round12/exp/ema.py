"""ema.py EPS SEED ACTOR SCENS ALPHA...: the network's action low-passed, a <- a + alpha (act - a), per episode
(ALPHA with a trailing x: x and y only)."""
import sys
import numpy as np
from common import like, table
from tornadodrone.policy import Agent
class S(Agent):
    alpha, xy_only = 1.0, False
    def reset(self, mask, m):
        if not hasattr(self, "a") or len(self.a) != len(mask):
            self.a = np.zeros((len(mask), 3)); self.fresh = np.ones(len(mask), bool)
        self.fresh[mask] = True
    def targets(self, m, active=None):
        act = np.array(self.act(self.observe(m.raw_obs)), dtype=float)
        self.a[self.fresh] = act[self.fresh]; self.fresh[:] = False
        self.a += self.alpha * (act - self.a)
        out = act.copy()
        if self.xy_only: out[:, :2] = self.a[:, :2]
        else: out = self.a.copy()
        return self.action_target(m.drone_pos, out, m.raw_obs)
b = Agent.load(sys.argv[3])
def make(v):
    ag = like(S, b)
    ag.alpha, ag.xy_only = float(v.rstrip("x")), v.endswith("x")
    return ag
table("alpha", 12, sys.argv[4].split(","), sys.argv[5:], make, int(sys.argv[1]), int(sys.argv[2]))
