"""resid.py EPS SEED ACTOR SCEN: the network's xy residual (action units) along / across the pad velocity, by height."""
import sys
import numpy as np
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from common import like, scenario
eps, seed, actor, scen = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]
REC = []
class R(Agent):
    def target(self, pos_m, raw_obs):
        a = np.array(self.act(self.observe(raw_obs)), dtype=float)
        pv = raw_obs[:, 12:15] + raw_obs[:, 3:6]
        sp = np.linalg.norm(pv[:, :2], axis=1)
        u = pv[:, :2] / np.maximum(sp, 1e-9)[:, None]
        along = (a[:, :2] * u).sum(1)
        cross = u[:, 0] * a[:, 1] - u[:, 1] * a[:, 0]
        rel = -raw_obs[:, 9:12]  # drone relative to pad
        behind = (rel[:, :2] * u).sum(1)
        REC.append(np.column_stack([sp, along, cross, a[:, 2], rel[:, 2], behind, np.linalg.norm(rel[:, :2], axis=1)]))
        return self.action_target(pos_m, a, raw_obs)
b = Agent.load(actor)
ag = like(R, b)
p = scenario(scen)
r = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed)
X = np.concatenate(REC)
mv = X[:, 0] > 0.08
for lo, hi in [(0.3, 1.0), (0.15, 0.3), (0.08, 0.15), (0.0, 0.08)]:
    s = mv & (X[:, 4] >= lo) & (X[:, 4] < hi)
    print(f"{scen} height {lo:.2f}-{hi:.2f}: n {s.sum():6d} along {X[s,1].mean():+.2f} (sd {X[s,1].std():.2f}) cross {X[s,2].mean():+.2f} (sd {X[s,2].std():.2f}) z {X[s,3].mean():+.2f}"
          f" | drone ahead of pad {100*X[s,5].mean():+.1f} cm, xy dist {100*X[s,6].mean():.1f} cm")
