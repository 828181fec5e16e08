"""fade.py EPS SEED ACTOR SCENS LO:HI...: the xy residual faded linearly from 1 at pad speed LO to 0 at HI [m/s]."""
import sys
import numpy as np
sys.argv, rest = sys.argv[:5], sys.argv[5:]
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, resolve_profile, with_controller
eps, seed, actor, scen = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4].split(",")
class F(Agent):
    lo, hi = 9.0, 10.0
    def target(self, pos_m, raw_obs):
        a = np.array(self.act(self.observe(raw_obs)), dtype=float)
        raw = np.atleast_2d(raw_obs)
        v = np.linalg.norm(raw[:, 12:14] + raw[:, 3:5], axis=1)
        a[:, :2] *= np.clip((self.hi - v) / (self.hi - self.lo), 0, 1)[:, None]
        return self.action_target(pos_m, a, raw_obs)
b = Agent.load(actor)
profiles = [with_controller(load_profile(resolve_profile(s, "scenarios")), "crazyflie-pid") for s in scen]
print("fade".ljust(12), " ".join(f"{s:>15s}" for s in scen), flush=True)
for spec in rest:
    ag = F(b.actor, b.source, b.action_scale_m, b.policy_hz, b.observation, b.observation_layout, b.action_mode, b.guidance)
    ag.lo, ag.hi = (float(x) for x in spec.split(":"))
    cells = []
    for p in profiles:
        s = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed).summary
        cells.append(f"{100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:4.2f}")
    print(spec.ljust(12), " ".join(f"{c:>15s}" for c in cells), flush=True)
