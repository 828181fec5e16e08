"""chasebias.py EPISODES SEED SCEN ACTOR|baseline: touchdown offset split along/across the pad's velocity."""
import sys, numpy as np
from tornadodrone.env.world import World
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, resolve_profile
eps, seed, scen, who = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]
p = load_profile(resolve_profile(scen, "scenarios"))
class W(World):
    def reset(self, *a, **k):
        super().reset(*a, **k); self.vtd = np.zeros((self.n, 3)); self.dtd = np.zeros((self.n, 3))
    def step(self, target):
        before = self.td_time > 0
        super().step(target)
        new = (self.td_time > 0) & ~before
        self.vtd[new] = self.pad.vel[new]; self.dtd[new] = self.vel[new]
box = {}
def mk(cfg, n): box["w"] = W(cfg, n=n); return box["w"]
if who == "baseline":
    r = run_scenario(p, lambda n, dt: EkfPidBaseline(n, dt, p.baseline), eps, seed, make_world=mk)
else:
    ag = Agent.load(who); r = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed, make_world=mk)
w = box["w"]; ok = w.status == 1
ok = np.asarray(r.episodes.outcome == "success")
v = w.vtd[ok, :2]; sp = np.linalg.norm(v, axis=1); u = v / np.maximum(sp, 1e-9)[:, None]
d = w.td_pos[ok, :2]
along = (d * u).sum(1) * 100; across = (d[:, 0] * -u[:, 1] + d[:, 1] * u[:, 0]) * 100
print(f"{who[-30:]:30s} {scen} success {ok.mean()*100:.1f}% offset {w.td_offset[ok].mean()*100:.2f} cm; along {along.mean():+.2f}±{along.std():.2f}; across {across.mean():+.2f}±{across.std():.2f}; |across| {np.abs(across).mean():.2f}; pad speed {sp.mean():.2f}; ttl {w.td_time[ok].mean():.2f}")
