"""gainramp.py EPISODES SEED ACTOR LO,HI...: x/y gain rising from the file's at LO m/s to 1 at HI m/s; fast case + chase."""
import sys
import numpy as np
from tornadodrone.env.action import guidance_target, residual_xy_fraction
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, parse_profile, resolve_scenarios, resolve_profile
eps, seed, actor = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
d = load_profile(resolve_scenarios("lmpl")[0]).model_dump(mode="json", exclude_unset=True)
d["env"].setdefault("pad", {}).update(max_axis_speed_mps=0.6, speed_mps=[0.3, 0.6]); d["name"] = "LMPL-fast-0.6"
profs = [parse_profile(d)] + [load_profile(resolve_profile(s, "scenarios")) for s in ("chase", "chase-wd-8500", "lmpl")]
base = Agent.load(actor)
class R(Agent):
    lo, hi = 9.0, 10.0
    def action_target(self, pos_m, action, raw_obs):
        g = self.guidance
        pad_pos = pos_m + raw_obs[:, 9:12]; pad_vel = raw_obs[:, 12:15] + raw_obs[:, 3:6]
        sp = np.linalg.norm(pad_vel[:, :2], axis=1)
        b = guidance_target(pos_m, pad_pos, pad_vel, g)
        f = np.ones_like(b)
        gain = g.residual_xy_gain + (1 - g.residual_xy_gain) * np.clip((sp - self.lo) / (self.hi - self.lo), 0, 1)
        f[:, :2] = (residual_xy_fraction(sp, g) / g.residual_xy_gain * gain)[:, None]
        return b + f * self.action_scale_m * np.clip(action, -1, 1)
for var in sys.argv[4:]:
    ag = R(base.actor, base.source, base.action_scale_m, base.policy_hz, base.observation, base.observation_layout, base.action_mode, base.guidance)
    ag.lo, ag.hi = map(float, var.split(","))
    cells = []
    for p in profs:
        r = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed); s = r.summary
        cells.append(f"{p.name} {100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:4.2f}")
    print(var.ljust(10), " | ".join(cells), flush=True)
