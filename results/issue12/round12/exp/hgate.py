"""hgate.py EPS SEED ACTOR SCENS VARIANT...: VARIANT 'h=H,xyh=F,zh=F,FIELD=V': below H m above the pad the
x/y residual is scaled by xyh and z by zh (on top of the file's law), other fields set the law."""
import sys
import numpy as np
from common import like, table
from tornadodrone.policy import Agent
class H(Agent):
    h, fxy, fz = 0.0, 1.0, 1.0
    def target(self, pos_m, raw_obs):
        a = np.array(self.act(self.observe(raw_obs)), dtype=float)
        low = (-raw_obs[:, 11] < self.h)
        a[low, :2] *= self.fxy; a[low, 2] *= self.fz
        return self.action_target(pos_m, a, raw_obs)
b = Agent.load(sys.argv[3])
def make(var):
    kv = dict(x.split("=") for x in var.split(",") if "=" in x)
    h, fxy, fz = float(kv.pop("h", 0)), float(kv.pop("xyh", 1)), float(kv.pop("zh", 1))
    ag = like(H, b, b.guidance.model_copy(update={k: float(v) for k, v in kv.items()}))
    ag.h, ag.fxy, ag.fz = h, fxy, fz
    return ag
table("variant", 28, sys.argv[4].split(","), sys.argv[5:], make, int(sys.argv[1]), int(sys.argv[2]))
