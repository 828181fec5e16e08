import sys, numpy as np
from tornadodrone.env.world import World
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, resolve_profile
agent = Agent.load(sys.argv[1]); scen = sys.argv[2]
p = load_profile(resolve_profile(scen, "scenarios"))
for who in ("agent", "baseline"):
    box = {}
    def mk(cfg, n): box["w"] = World(cfg, n=n); return box["w"]
    if who == "agent":
        run_scenario(agent.fit(p), lambda n, dt: agent, 200, 7, make_world=mk)
    else:
        run_scenario(p, lambda n, dt: EkfPidBaseline(n, dt, p.baseline), 200, 7, make_world=mk)
    w = box["w"]
    # pad frame offsets unknown; use td_pos vs final pad pos (static pad)
    rel = w.td_pos[:, :2] * 100
    print(who, "mean vec cm", rel.mean(0).round(2), "std", rel.std(0).round(2), "mean |.|", np.linalg.norm(rel, axis=1).mean().round(2), "td_offset", (w.td_offset.mean()*100).round(2))
