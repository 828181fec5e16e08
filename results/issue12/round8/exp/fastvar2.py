"""fastvar2.py EPS SEED ACTOR VARIANT...: var.py's variants on LMPL-fast-0.6."""
import sys
import numpy as np
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, parse_profile, resolve_scenarios
eps, seed, actor = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
d = load_profile(resolve_scenarios("lmpl")[0]).model_dump(mode="json", exclude_unset=True)
d["env"].setdefault("pad", {}).update(max_axis_speed_mps=0.6, speed_mps=[0.3, 0.6]); d["name"] = "LMPL-fast-0.6"
p = parse_profile(d)
class Z(Agent):
    fxy, fz = 1.0, 1.0
    def target(self, pos_m, raw_obs):
        a = np.array(self.act(self.observe(raw_obs)), dtype=float)
        a[:, :2] *= self.fxy; a[:, 2] *= self.fz
        return self.action_target(pos_m, a, raw_obs)
base = Agent.load(actor)
for var in sys.argv[4:]:
    kv = dict(x.split("=") for x in var.split(",") if "=" in x)
    fxy, fz = float(kv.pop("xy", 1)), float(kv.pop("z", 1))
    g = base.guidance.model_copy(update={k: (None if v == "none" else float(v)) for k, v in kv.items()})
    ag = Z(base.actor, base.source, base.action_scale_m, base.policy_hz, base.observation, base.observation_layout, base.action_mode, g)
    ag.fxy, ag.fz = fxy, fz
    r = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed); s = r.summary
    print(var.ljust(40), f"{100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:4.2f}", r.episodes.outcome.value_counts().to_dict(), flush=True)
