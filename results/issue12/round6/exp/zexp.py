"""zexp.py EPISODES SEED ACTOR SCENS VARIANT...: z-residual variants. VARIANT: zf=F (z scaled), zneg (z only down), zgate (z off on still pads too)."""
import sys
import numpy as np
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, resolve_profile
eps, seed, actor, scen = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4].split(",")
class Z(Agent):
    mode = "-"
    def target(self, pos_m, raw_obs):
        a = np.array(self.act(self.observe(raw_obs)), dtype=float)
        if self.mode.startswith("zf="): a[:, 2] *= float(self.mode[3:])
        elif self.mode == "zneg": a[:, 2] = np.minimum(a[:, 2], 0)
        elif self.mode == "zpos": a[:, 2] = np.maximum(a[:, 2], 0)
        elif self.mode.startswith("zgate"):
            v = np.linalg.norm((raw_obs[:, 12:15] + raw_obs[:, 3:6])[:, :2], axis=1)
            a[:, 2] *= np.clip((v - 0.03) / 0.05, 0, 1)
        return self.action_target(pos_m, a, raw_obs)
profiles = [load_profile(resolve_profile(s, "scenarios")) for s in scen]
print("variant".ljust(12), " ".join(f"{s:>15s}" for s in scen), flush=True)
base = Agent.load(actor)
for var in sys.argv[5:]:
    ag = Z(base.actor, base.source, base.action_scale_m, base.policy_hz, base.observation, base.observation_layout, base.action_mode, base.guidance)
    ag.mode = var
    cells = []
    for p in profiles:
        s = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed).summary
        cells.append(f"{100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:4.2f}")
    print(var.ljust(12), " ".join(f"{c:>15s}" for c in cells), flush=True)
