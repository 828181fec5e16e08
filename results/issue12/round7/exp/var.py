"""var.py EPISODES SEED ACTOR SCENS VARIANT...: VARIANT 'xy=F,z=F,FIELD=V' (guidance fields) ; 'base' = as file."""
import sys
import numpy as np
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, resolve_profile
eps, seed, actor, scen = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4].split(",")
class Z(Agent):
    fxy, fz = 1.0, 1.0
    def target(self, pos_m, raw_obs):
        a = np.array(self.act(self.observe(raw_obs)), dtype=float)
        a[:, :2] *= self.fxy; a[:, 2] *= self.fz
        return self.action_target(pos_m, a, raw_obs)
profiles = [load_profile(resolve_profile(s, "scenarios")) for s in scen]
print("variant".ljust(28), " ".join(f"{s:>15s}" for s in scen), "   mean", flush=True)
base = Agent.load(actor)
for var in sys.argv[5:]:
    kv = dict(x.split("=") for x in var.split(",") if "=" in x)
    fxy, fz = float(kv.pop("xy", 1)), float(kv.pop("z", 1))
    g = base.guidance.model_copy(update={k: (None if v == "none" else float(v)) for k, v in kv.items()})
    ag = Z(base.actor, base.source, base.action_scale_m, base.policy_hz, base.observation, base.observation_layout, base.action_mode, g)
    ag.fxy, ag.fz = fxy, fz
    cells = []; tot = [0, 0]
    for p in profiles:
        s = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed).summary
        cells.append(f"{100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:4.2f}")
        tot[0] += s['success_rate']; tot[1] += s['precision_cm']['mean']
    print(var.ljust(28), " ".join(f"{c:>15s}" for c in cells), f"{100*tot[0]/len(scen):5.1f}% {tot[1]/len(scen):4.2f}", flush=True)
