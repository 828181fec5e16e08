"""tdvec.py EPS SEED ACTOR|base SCEN [fxy_along fxy_cross fz]: touchdown offset along / across the pad's velocity."""
import sys
import numpy as np
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.env.world import World
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from common import like, scenario
eps, seed, actor, scen = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]
fa, fc, fz = (float(x) for x in (sys.argv[5:8] if len(sys.argv) > 5 else (1, 1, 1)))
W = {}
class RW(World):
    def step(self, target):
        before = self.td_time.copy()
        super().step(target)
        new = (before <= 0) & (self.td_time > 0)
        if new.any():
            W.setdefault("rel", np.zeros((self.n, 3)))[new] = self.td_pos[new]
            W.setdefault("vel", np.zeros((self.n, 3)))[new] = self.pad.vel[new]
class Z(Agent):
    def target(self, pos_m, raw_obs):
        a = np.array(self.act(self.observe(raw_obs)), dtype=float)
        pv = raw_obs[:, 12:15] + raw_obs[:, 3:6]
        sp = np.linalg.norm(pv[:, :2], axis=1, keepdims=True)
        u = np.where(sp > 0.05, pv[:, :2] / np.maximum(sp, 1e-9), 0.0)
        along = (a[:, :2] * u).sum(1, keepdims=True) * u
        a[:, :2] = fa * along + fc * (a[:, :2] - along)
        a[:, 2] *= fz
        return self.action_target(pos_m, a, raw_obs)
p = scenario(scen)
if actor == "base":
    mk, pp = (lambda n, dt: EkfPidBaseline(n, dt, p.baseline)), p
else:
    b = Agent.load(actor)
    upd = {k: float(v) for k, v in (x.split("=") for x in sys.argv[8:])}
    ag = like(Z, b, b.guidance.model_copy(update=upd))
    mk, pp = (lambda n, dt: ag), ag.fit(p)
r = run_scenario(pp, mk, eps, seed, make_world=lambda cfg, n: RW(cfg, n=n))
rel, vel = W["rel"], W["vel"]
sp = np.linalg.norm(vel[:, :2], axis=1)
u = vel[:, :2] / np.maximum(sp, 1e-9)[:, None]
along = (rel[:, :2] * u).sum(1)
cross = u[:, 0] * rel[:, 1] - u[:, 1] * rel[:, 0]
ok = np.isfinite(r.episodes.touchdown_offset_cm.values)
print(f"{scen} {actor[-30:]} f=({fa},{fc},{fz}) {sys.argv[8:]} success {100*r.summary['success_rate']:.1f}% mean {r.summary['precision_cm']['mean']:.2f} cm"
      f" | along mean {100*along[ok].mean():+.2f} sd {100*along[ok].std():.2f} | cross mean {100*cross[ok].mean():+.2f} sd {100*cross[ok].std():.2f} cm")
