"""ema.py EPS SEED ACTOR SCENS ALPHA...: the network's action low-passed, a <- a + alpha (act - a), per episode."""
import sys
import numpy as np
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, resolve_profile, with_controller
eps, seed, actor, scen = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4].split(",")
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
profiles = [with_controller(load_profile(resolve_profile(s, "scenarios")), "crazyflie-pid") for s in scen]
print("alpha".ljust(12), " ".join(f"{s:>15s}" for s in scen), "   mean", flush=True)
b = Agent.load(actor)
for v in sys.argv[5:]:
    ag = S(b.actor, b.source, b.action_scale_m, b.policy_hz, b.observation, b.observation_layout, b.action_mode, b.guidance)
    ag.alpha, ag.xy_only = float(v.rstrip("x")), v.endswith("x")
    cells, tot = [], [0, 0]
    for p in profiles:
        s = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed).summary
        cells.append(f"{100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:4.2f}")
        tot[0] += s['success_rate']; tot[1] += s['precision_cm']['mean']
    print(v.ljust(12), " ".join(f"{c:>15s}" for c in cells), f"{100*tot[0]/len(scen):5.1f}% {tot[1]/len(scen):4.2f}", flush=True)
