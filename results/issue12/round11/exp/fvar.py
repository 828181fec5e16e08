"""fvar.py EPISODES SEED ACTOR|base SCENS VARIANT...: as round7 var.py, plus scenario names fast6 / fast8
(LMPL with pad speeds 0.3-0.6 / 0.4-0.8 m/s). VARIANT 'xy=F,z=F,FIELD=V' sets guidance fields ('base' = as file);
with ACTOR 'base', FIELD=V set the crazyflie-pid baseline's fields."""
import sys
import numpy as np
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, parse_profile, resolve_profile, with_controller
eps, seed, actor, scen = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4].split(",")
def prof(s):
    if s.startswith("fast"):
        lo, hi = {"fast6": (0.3, 0.6), "fast8": (0.4, 0.8)}[s]
        d = load_profile(resolve_profile("lmpl", "scenarios")).model_dump(mode="json", exclude_unset=True)
        d["env"].setdefault("pad", {}).update({"max_axis_speed_mps": hi, "speed_mps": [lo, hi]})
        d["name"] = s
        return with_controller(parse_profile(d), "crazyflie-pid")
    return with_controller(load_profile(resolve_profile(s, "scenarios")), "crazyflie-pid")
class Z(Agent):
    fxy, fz = 1.0, 1.0
    def target(self, pos_m, raw_obs):
        a = np.array(self.act(self.observe(raw_obs)), dtype=float)
        a[:, :2] *= self.fxy; a[:, 2] *= self.fz
        return self.action_target(pos_m, a, raw_obs)
profiles = [prof(s) for s in scen]
print("variant".ljust(28), " ".join(f"{s:>15s}" for s in scen), "   mean", flush=True)
base = None if actor == "base" else Agent.load(actor)
for var in sys.argv[5:]:
    kv = dict(x.split("=") for x in var.split(",") if "=" in x)
    fxy, fz = float(kv.pop("xy", 1)), float(kv.pop("z", 1))
    upd = {k: (None if v == "none" else float(v)) for k, v in kv.items()}
    cells = []; tot = [0, 0]
    for p in profiles:
        if base is None:
            bc = p.baseline.model_copy(update=upd)
            mk, pp = (lambda n, dt, bc=bc: EkfPidBaseline(n, dt, bc)), p
        else:
            g = base.guidance.model_copy(update=upd)
            ag = Z(base.actor, base.source, base.action_scale_m, base.policy_hz, base.observation, base.observation_layout, base.action_mode, g)
            ag.fxy, ag.fz = fxy, fz
            mk, pp = (lambda n, dt, ag=ag: ag), ag.fit(p)
        s = run_scenario(pp, mk, eps, seed).summary
        cells.append(f"{100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:4.2f}")
        tot[0] += s['success_rate']; tot[1] += s['precision_cm']['mean']
    print(var.ljust(28), " ".join(f"{c:>15s}" for c in cells), f"{100*tot[0]/len(scen):5.1f}% {tot[1]/len(scen):4.2f}", flush=True)
