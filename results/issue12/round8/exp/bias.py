"""bias.py EPS SEED SCEN ACTOR|baseline [xy z]: SPL touchdown offset mean vector and spread, time to land."""
import sys, numpy as np
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, resolve_profile
eps, seed, scen, who = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]
fxy, fz = (float(sys.argv[5]), float(sys.argv[6])) if len(sys.argv) > 6 else (1.0, 1.0)
p = load_profile(resolve_profile(scen, "scenarios"))
box = {}
from tornadodrone.env.world import World
def mk(cfg, n): box["w"] = World(cfg, n=n); return box["w"]
class Z(Agent):
    def target(self, pos_m, raw_obs):
        a = np.array(self.act(self.observe(raw_obs)), dtype=float); a[:, :2] *= fxy; a[:, 2] *= fz
        return self.action_target(pos_m, a, raw_obs)
if who == "baseline":
    r = run_scenario(p, lambda n, dt: EkfPidBaseline(n, dt, p.baseline), eps, seed, make_world=mk)
else:
    b = Agent.load(who); ag = Z(b.actor, b.source, b.action_scale_m, b.policy_hz, b.observation, b.observation_layout, b.action_mode, b.guidance)
    r = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed, make_world=mk)
w = box["w"]; ok = np.asarray(r.episodes.outcome == "success")
d = w.td_pos[ok, :2] * 100
print(f"{who[-12:]} {fxy} {fz} {scen}: ok {ok.mean()*100:.1f}% off {w.td_offset[ok].mean()*100:.2f} mean ({d[:,0].mean():+.2f},{d[:,1].mean():+.2f}) std ({d[:,0].std():.2f},{d[:,1].std():.2f}) ttl {w.td_time[ok].mean():.2f}")
