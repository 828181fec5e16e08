import sys, numpy as np
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, resolve_profile
p = load_profile(resolve_profile(sys.argv[1], "scenarios"))
base = Agent.load("tornadodrone/policies/tornado.safetensors")
sp = []; az = []
class Z(Agent):
    def target(self, pos_m, raw_obs):
        a = np.array(self.act(self.observe(raw_obs)), dtype=float)
        v = np.linalg.norm((raw_obs[:, 12:15] + raw_obs[:, 3:6])[:, :2], axis=1)
        sp.append(v); az.append(a.copy())
        return self.action_target(pos_m, a, raw_obs)
ag = Z(base.actor, base.source, base.action_scale_m, base.policy_hz, base.observation, base.observation_layout, base.action_mode, base.guidance)
run_scenario(ag.fit(p), lambda n, dt: ag, 100, 7)
sp = np.concatenate(sp); az = np.concatenate(az)
print("pad speed est percentiles 50/90/99", np.percentile(sp, [50, 90, 99]).round(3))
print("action mean", az.mean(0).round(3), "std", az.std(0).round(3))
