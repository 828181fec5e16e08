"""fasttrace.py EPS SEED LO HI ACTOR: why LMPL-fast episodes time out."""
import sys
import numpy as np
from tornadodrone.env.observation import measure
from tornadodrone.env.world import World
from tornadodrone.evaluation.runner import episode_seeds
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, parse_profile, resolve_scenarios
eps, seed, lo, hi, who = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]), sys.argv[5]
d = load_profile(resolve_scenarios("lmpl")[0]).model_dump(mode="json", exclude_unset=True)
d["env"].setdefault("pad", {}).update({"max_axis_speed_mps": hi, "speed_mps": [lo, hi]})
p = parse_profile(d)
ag = Agent.load(who)
import os
if os.environ.get("G"):
    upd = {k: float(v) for k, v in (x.split("=") for x in os.environ["G"].split(","))}
    ag = Agent(ag.actor, ag.source, ag.action_scale_m, ag.policy_hz, ag.observation, ag.observation_layout, ag.action_mode, ag.guidance.model_copy(update=upd))
p = ag.fit(p)
cfg = p.env; n = eps
w = World(cfg, n=n); w.reset(seeds=episode_seeds(seed, n))
ctrl = ag; m = measure(w, cfg.realism); ctrl.reset(np.ones(n, bool), m)
T = cfg.max_policy_steps
dist = np.full((T, n), np.nan); hgt = np.full((T, n), np.nan); spd = np.full((T, n), np.nan); tz = np.full((T,n), np.nan)
for t in range(T):
    act = ~w.done
    if not act.any(): break
    tg = ctrl.targets(m, act); w.step(tg)
    rel = w.pos - w.pad.pos
    dist[t, act] = np.linalg.norm(rel[act, :2], axis=1); hgt[t, act] = rel[act, 2]
    spd[t, act] = np.linalg.norm(w.pad.vel[act, :2], axis=1); tz[t, act] = (tg - w.pad.pos)[act, 2]
    m = measure(w, cfg.realism)
st = w.status
from tornadodrone.env.world import Status, Crash
import collections
to = np.flatnonzero(st != Status.SUCCESS)
ok = np.flatnonzero(st == Status.SUCCESS)
def row(i):
    return f"ep {i:3d} status {int(st[i])} pad speed mean {np.nanmean(spd[:, i]):.2f} max {np.nanmax(spd[:, i]):.2f} | xy dist mean {np.nanmean(dist[:, i]):.3f} p10 {np.nanpercentile(dist[:, i],10):.3f} | height min {np.nanmin(hgt[:, i]):.3f} mean {np.nanmean(hgt[:, i]):.3f} | target z rel mean {np.nanmean(tz[:, i]):.3f}"
print("crash codes", collections.Counter(Crash(int(c)).name for c in w.crash_code[to]) )
for i in to: print(row(i))
import collections
sp = np.array([np.nanmean(spd[:, i]) for i in range(n)]); b = np.digitize(sp, [0.5,0.6,0.7,0.75]); print('by speed band (<0.5,0.5-0.6,0.6-0.7,0.7-0.75,>0.75): success', [f'{(st[b==k]==Status.SUCCESS).mean():.2f}/{(b==k).sum()}' for k in range(5)])
print("successes: pad speed mean", np.mean([np.nanmean(spd[:, i]) for i in ok]).round(3), "fails:", np.mean([np.nanmean(spd[:, i]) for i in to]).round(3))
import os
i = int(os.environ.get("EP", "4"))
for t in range(0, T, 3):
    if np.isnan(dist[t, i]): break
    print(f"t {t/30:5.2f} spd {spd[t,i]:.2f} dist {dist[t,i]:.3f} h {hgt[t,i]:.3f} tz {tz[t,i]:.3f}")
