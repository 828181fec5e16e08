"""turn_gate.py EPS SEED ACTOR SCENS VARIANT...: the agent with its horizontal residual gated on how much the
pad's estimated velocity changed within the last window_s (the law's constant-velocity prediction is exact on
a straight run, so the residual is there for the manoeuvres). VARIANT 'win=S,lo=A,hi=B,xy=F,FIELD=V':
fraction 0 below a change of lo m/s, 1 above hi, linear between; win=0 is the file's agent."""
import sys
sys.path.insert(0, __file__.rsplit("/round14", 1)[0] + "/round12/exp")
import numpy as np
from common import like, table
from tornadodrone.policy import Agent


class G(Agent):
    win_s, lo, hi, fxy = 0.0, 0.1, 0.2, 1.0

    def reset(self, mask, m):
        k = max(1, int(round(self.win_s * self.policy_hz)))
        vel = m.raw_obs[:, 12:14] + m.raw_obs[:, 3:5]
        if not hasattr(self, "hist") or self.hist.shape[1] != len(mask):
            self.hist = np.repeat(vel[None], k, axis=0)
        self.hist[:, mask] = vel[mask][None]

    def targets(self, m, active=None):
        a = np.array(self.act(self.observe(m.raw_obs)), dtype=float)
        vel = m.raw_obs[:, 12:14] + m.raw_obs[:, 3:5]
        if self.win_s > 0:
            change = np.linalg.norm(self.hist - vel[None], axis=2).max(axis=0)
            self.hist = np.roll(self.hist, 1, axis=0); self.hist[0] = vel
            g = np.clip((change - self.lo) / max(self.hi - self.lo, 1e-9), 0.0, 1.0)
            a[:, :2] *= g[:, None]
        a[:, :2] *= self.fxy
        return self.action_target(m.drone_pos, a, m.raw_obs)


b = Agent.load(sys.argv[3])


def make(var):
    kv = dict(x.split("=") for x in var.split(",") if "=" in x)
    win, lo, hi, fxy = (float(kv.pop(k, d)) for k, d in (("win", 0), ("lo", 0.1), ("hi", 0.2), ("xy", 1)))
    upd = {k: (None if v == "none" else float(v)) for k, v in kv.items()}
    ag = like(G, b, b.guidance.model_copy(update=upd))
    ag.win_s, ag.lo, ag.hi, ag.fxy = win, lo, hi, fxy
    return ag


table("variant", 30, sys.argv[4].split(","), sys.argv[5:], make, int(sys.argv[1]), int(sys.argv[2]))
