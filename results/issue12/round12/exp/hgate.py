"""hgate.py EPS SEED ACTOR SCENS VARIANT...: VARIANT 'h=H,xyh=F,zh=F,FIELD=V': below H m above the pad the
x/y residual is scaled by xyh and z by zh (on top of the file's law), other fields set the law."""
import sys
import numpy as np
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, resolve_profile, with_controller
eps, seed, actor, scen = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4].split(",")
class H(Agent):
    h, fxy, fz = 0.0, 1.0, 1.0
    def target(self, pos_m, raw_obs):
        a = np.array(self.act(self.observe(raw_obs)), dtype=float)
        low = (-raw_obs[:, 11] < self.h)
        a[low, :2] *= self.fxy; a[low, 2] *= self.fz
        return self.action_target(pos_m, a, raw_obs)
profiles = [with_controller(load_profile(resolve_profile(s, "scenarios")), "crazyflie-pid") for s in scen]
print("variant".ljust(28), " ".join(f"{s:>15s}" for s in scen), "   mean", flush=True)
b = Agent.load(actor)
for var in sys.argv[5:]:
    kv = dict(x.split("=") for x in var.split(",") if "=" in x)
    h, fxy, fz = float(kv.pop("h", 0)), float(kv.pop("xyh", 1)), float(kv.pop("zh", 1))
    g = b.guidance.model_copy(update={k: float(v) for k, v in kv.items()})
    ag = H(b.actor, b.source, b.action_scale_m, b.policy_hz, b.observation, b.observation_layout, b.action_mode, g)
    ag.h, ag.fxy, ag.fz = h, fxy, fz
    cells, tot = [], [0, 0]
    for p in profiles:
        s = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed).summary
        cells.append(f"{100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:4.2f}")
        tot[0] += s['success_rate']; tot[1] += s['precision_cm']['mean']
    print(var.ljust(28), " ".join(f"{c:>15s}" for c in cells), f"{100*tot[0]/len(scen):5.1f}% {tot[1]/len(scen):4.2f}", flush=True)
