"""ekfagent.py EPS SEED ACTOR SCENS VARIANT...: the agent with its law fed by the baseline's pad Kalman filter
instead of the observation's measured pad and mocap velocity. VARIANT 'ekf=0|1,xy=F,z=F,acc=A,FIELD=V' (acc: the
filter's acceleration noise, m/s^2)."""
import sys
import numpy as np
from common import like, table
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.policy import Agent
class E(Agent):
    use_ekf, fxy, fz, acc = 1, 1.0, 1.0, 1.0
    def fit(self, profile):
        self.filter_cfg = profile.baseline.model_copy(update={"accel_noise_mps2": self.acc})
        return super().fit(profile)
    def reset(self, mask, m):
        self.kf = EkfPidBaseline(len(mask), 1 / self.policy_hz, self.filter_cfg)
        self.kf.reset(mask, m)
    def targets(self, m, active=None):
        self.kf.targets(m, active)
        a = np.array(self.act(self.observe(m.raw_obs)), dtype=float)
        a[:, :2] *= self.fxy; a[:, 2] *= self.fz
        raw = m.raw_obs
        if self.use_ekf:  # the observation's pad fields replaced by the filter's: the same action contract
            est, raw = self.kf.pad_estimate, m.raw_obs.copy()
            raw[:, 9:12] = est[:, :3] - m.drone_pos
            raw[:, 12:15] = est[:, 3:] - m.raw_obs[:, 3:6]
        return self.action_target(m.drone_pos, a, raw)
b = Agent.load(sys.argv[3])
def make(var):
    kv = dict(x.split("=") for x in var.split(",") if "=" in x)
    ekf, fxy, fz, acc = int(kv.pop("ekf", 1)), float(kv.pop("xy", 1)), float(kv.pop("z", 1)), float(kv.pop("acc", 1))
    ag = like(E, b, b.guidance.model_copy(update={k: float(v) for k, v in kv.items()}))
    ag.use_ekf, ag.fxy, ag.fz, ag.acc = ekf, fxy, fz, acc
    return ag
table("variant", 28, sys.argv[4].split(","), sys.argv[5:], make, int(sys.argv[1]), int(sys.argv[2]))
