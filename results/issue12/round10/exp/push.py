"""push.py EPS SEED SCENS WHO PUSH...: WHO (agent,baseline or one of them) with the law's final push (5 cm under the pad top) changed."""
import sys
import numpy as np
import tornadodrone.env.action as act
import tornadodrone.ekf.baseline as bl
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent, BUNDLED_POLICY
from tornadodrone.profiles import load_profile, resolve_profile

orig = act.guidance_target
eps, seed, scen, whos = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3].split(","), sys.argv[4].split(",")
ps = [load_profile(resolve_profile(s, "scenarios")) for s in scen]
ag = Agent.load(BUNDLED_POLICY)
for push in map(float, sys.argv[5:]):
    def gt(drone, pad, vel, g, push=push):
        t = orig(drone, pad, vel, g)
        low = (drone[:, 2] - pad[:, 2] < g.final_height_m) & (np.abs(t[:, 2] - (pad[:, 2] - 0.05)) < 1e-9)
        t[low, 2] = pad[low, 2] - push
        return t
    act.guidance_target = bl.guidance_target = gt
    for who in whos:
        cells = []
        for p in ps:
            r = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed) if who == "agent" else run_scenario(
                p, lambda n, dt: EkfPidBaseline(n, dt, p.baseline), eps, seed)
            s, e = r.summary, r.episodes
            tail = 100 * (e["touchdown_offset_cm"] > 5).mean()
            cells.append(f"{p.name} {100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:.2f} >5:{tail:.1f}% t{e['time_to_land_s'].mean():.2f}")
        print(f"push {push:.2f} {who:8s}", " | ".join(cells), flush=True)
