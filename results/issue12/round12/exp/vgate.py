"""vgate.py EPS SEED ACTOR SCENS VMAX...: hold the height (no descent) while the horizontal speed relative to the pad
exceeds VMAX m/s (0: off). Scen names: table scenarios, fast6, fast8."""
import sys
import numpy as np
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, parse_profile, resolve_profile, with_controller
eps, seed, actor, scen = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4].split(",")
def prof(s):
    if s.startswith("fast"):
        lo, hi = {"fast6": (0.3, 0.6), "fast8": (0.4, 0.8)}[s]
        d = load_profile(resolve_profile("lmpl", "scenarios")).model_dump(mode="json", exclude_unset=True)
        d["env"].setdefault("pad", {}).update({"max_axis_speed_mps": hi, "speed_mps": [lo, hi]})
        return with_controller(parse_profile(d), "crazyflie-pid")
    return with_controller(load_profile(resolve_profile(s, "scenarios")), "crazyflie-pid")
class V(Agent):
    vmax = 0.0
    def target(self, pos_m, raw_obs):
        t = super().target(pos_m, raw_obs)
        if self.vmax > 0:
            vrel = np.linalg.norm(raw_obs[:, 12:14], axis=1)
            hold = vrel > self.vmax
            t[hold, 2] = np.maximum(t[hold, 2], pos_m[hold, 2])
        return t
profiles = [prof(s) for s in scen]
print("vmax".ljust(8), " ".join(f"{s:>15s}" for s in scen), flush=True)
b = Agent.load(actor)
for v in sys.argv[5:]:
    ag = V(b.actor, b.source, b.action_scale_m, b.policy_hz, b.observation, b.observation_layout, b.action_mode, b.guidance)
    ag.vmax = float(v)
    cells = []
    for p in profiles:
        s = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed).summary
        cells.append(f"{100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:4.2f}")
    print(v.ljust(8), " ".join(f"{c:>15s}" for c in cells), flush=True)
